"""A ROS 1 master and child nodes for tests, on this machine only.

:class:`RosMaster` starts Debian's ``rosmaster --core`` on a free port of 127.0.0.1 with its own
``ROS_HOME`` and log folder, and gives the environment its children need (``ROS_MASTER_URI``
and ``ROS_IP`` on 127.0.0.1, ``ROS_HOSTNAME`` unset). With ``ROS_IP`` on a loopback address,
rosgraph binds every XML-RPC and TCPROS server to it (``rosgraph.network.get_bind_address``),
the master's and the nodes' alike, so nothing listens on another interface::

    with RosMaster() as master:
        with master.spawn(["sim-driver", "--object", "soda_can"], name="driver") as driver:
            driver.wait_for_file(ready, timeout=20.0)
            ...

:func:`spawn` starts ``python -m tactile_grasp.ros1 ...`` (or any Python argv) with its output
in files; a :class:`Child` is killed with its process group when its ``with`` block ends, when
the master stops, and at the latest when the interpreter exits. :func:`require_ros1` is for
pytest: a skip that names ``scripts/install-ros1.sh``, or a failure under ``CI=true``.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import warnings
import weakref
import xmlrpc.client
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any, TypeVar

from tactile_grasp.exceptions import RosUnavailableError

#: The loopback address every ROS process of the harness binds to.
LOOPBACK = "127.0.0.1"

#: What a machine without ROS 1 needs to run the ROS tests.
INSTALL_HINT = (
    "ROS 1 is not installed: run `sudo bash scripts/install-ros1.sh` (Debian's rospy, rosmaster, actionlib)"
)

_T = TypeVar("_T")

# Children still running; killed at exit if a test forgot (or a fixture was interrupted).
_live_children: weakref.WeakSet[Child] = weakref.WeakSet()


def ros1_available() -> tuple[bool, str]:
    """Whether the ROS tests can run here: ``rosmaster`` on ``PATH`` and rospy, actionlib and
    the message packages importable (through :func:`tactile_grasp.ros1._ros.import_rospy`).

    Returns:
        ``(True, "")``, or ``(False, the reason with the install command)``.
    """
    if shutil.which("rosmaster") is None:
        return False, f"`rosmaster` is not on PATH. {INSTALL_HINT}"
    from tactile_grasp.ros1._ros import import_rospy

    try:
        import_rospy()
    except RosUnavailableError as e:
        return False, f"{e}. {INSTALL_HINT}"
    return True, ""


def require_ros1() -> None:
    """For a pytest fixture or test: returns when ROS 1 is usable; otherwise skips with the
    reason (and the install script), or fails when ``CI=true``, where the ROS tests must run."""
    import pytest

    ok, reason = ros1_available()
    if ok:
        return
    if os.environ.get("CI", "").lower() == "true":
        pytest.fail(f"CI=true and the ROS 1 tests cannot run: {reason}", pytrace=False)
    # Loud: a skip alone is one "s" in pytest's progress line (its reason only with -rs); a
    # warning is printed in the warnings summary of every run.
    warnings.warn(f"ROS 1 tests SKIPPED: {reason}", RuntimeWarning, stacklevel=2)
    pytest.skip(f"ROS 1 tests skipped: {reason}")


def free_port(host: str = LOOPBACK) -> int:
    """A TCP port that was free on ``host`` a moment ago (the kernel's choice)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def listening_addresses(port: int) -> list[str]:
    """The local IPv4/IPv6 addresses on which a socket listens on TCP ``port`` (Linux: read from
    ``/proc/net/tcp`` and ``/proc/net/tcp6``), e.g. ``["127.0.0.1"]``."""
    found = []
    for table, width in (("/proc/net/tcp", 8), ("/proc/net/tcp6", 32)):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            fields = line.split()
            local, state = fields[1], fields[3]
            address, _, port_hex = local.partition(":")
            # 0A: TCP_LISTEN.
            if state != "0A" or int(port_hex, 16) != port or len(address) != width:
                continue
            raw = bytes.fromhex(address)
            if width == 8:
                found.append(socket.inet_ntop(socket.AF_INET, raw[::-1]))
            else:
                # /proc stores each 32-bit word in host (little-endian) order.
                words = b"".join(raw[i : i + 4][::-1] for i in range(0, 16, 4))
                found.append(socket.inet_ntop(socket.AF_INET6, words))
    return found


_W = TypeVar("_W", bound="_WithBlock")


class _WithBlock:
    """A ``with`` block that starts (the block's value is :meth:`start`'s) and stops."""

    def start(self: _W) -> _W:
        raise NotImplementedError

    def stop(self) -> None:
        raise NotImplementedError

    def __enter__(self: _W) -> _W:
        return self.start()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()


class Child(_WithBlock):
    """A child process with its stdout and stderr in files, in its own process group (so its
    own children die with it). Use it as a context manager, or call :meth:`kill`."""

    def __init__(
        self,
        argv: Sequence[str],
        *,
        env: Mapping[str, str],
        log_dir: Path,
        name: str,
        cwd: Path | None = None,
    ) -> None:
        self.name = name
        self.argv = list(argv)
        log_dir.mkdir(parents=True, exist_ok=True)
        self.stdout_path = log_dir / f"{name}.stdout"
        self.stderr_path = log_dir / f"{name}.stderr"
        with open(self.stdout_path, "wb") as out, open(self.stderr_path, "wb") as err:
            self.process = subprocess.Popen(
                self.argv,
                env=dict(env),
                cwd=cwd if cwd is not None else log_dir,
                stdin=subprocess.DEVNULL,
                stdout=out,
                stderr=err,
                start_new_session=True,
            )
        _live_children.add(self)

    @property
    def pid(self) -> int:
        return self.process.pid

    @property
    def returncode(self) -> int | None:
        """The exit code once it has exited (negative: killed by that signal), else None."""
        return self.process.poll()

    def output(self) -> str:
        """stdout and stderr so far, for assertion messages."""
        parts = []
        for label, path in (("stdout", self.stdout_path), ("stderr", self.stderr_path)):
            text = path.read_text(errors="replace") if path.exists() else ""
            parts.append(f"--- {self.name} {label} ---\n{text}")
        return "\n".join(parts)

    def wait_for(self, predicate: Callable[[], _T], what: str, timeout: float, poll: float = 0.02) -> _T:
        """Polls ``predicate()`` until it returns a truthy value (returned), the child exits, or
        ``timeout`` s pass.

        Raises:
            TimeoutError, RuntimeError (the child exited): with the child's output.
        """
        deadline = time.monotonic() + timeout
        while True:
            value = predicate()
            if value:
                return value
            if self.returncode is not None:
                raise RuntimeError(
                    f"{self.name} exited with {self.returncode} while waiting for {what}\n{self.output()}"
                )
            if time.monotonic() > deadline:
                raise TimeoutError(f"{self.name}: no {what} within {timeout} s\n{self.output()}")
            time.sleep(poll)

    def wait_for_file(self, path: str | os.PathLike[str], timeout: float) -> Path:
        """Waits until ``path`` exists (a ready file the child writes)."""
        p = Path(path)
        self.wait_for(p.exists, f"file {p.name}", timeout)
        return p

    def wait(self, timeout: float) -> int:
        """Waits for the exit, at most ``timeout`` s (then kills it and raises TimeoutError)."""
        try:
            return self.process.wait(timeout)
        except subprocess.TimeoutExpired:
            self.kill()
            raise TimeoutError(f"{self.name} still running after {timeout} s\n{self.output()}") from None

    def signal(self, sig: int) -> None:
        """Sends ``sig`` to the child itself (not its group), e.g. SIGTERM or SIGINT."""
        if self.returncode is None:
            self.process.send_signal(sig)

    def kill(self, grace: float = 3.0) -> int:
        """SIGTERM to the process group, then SIGKILL after ``grace`` s; returns the exit code."""
        if self.process.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.process.pid, signal.SIGTERM)
            try:
                self.process.wait(grace)
            except subprocess.TimeoutExpired:
                pass
        # The group may outlive the leader (a grandchild): always sweep it.
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(self.process.pid, signal.SIGKILL)
        code = self.process.wait()
        _live_children.discard(self)
        return code

    def start(self) -> Child:
        """The child runs from its construction: the ``with`` block only kills it at its end."""
        return self

    def stop(self) -> None:
        """:meth:`kill`."""
        self.kill()


def spawn(
    args: Sequence[str],
    *,
    env: Mapping[str, str],
    log_dir: str | os.PathLike[str],
    name: str,
    module: str | None = "tactile_grasp.ros1",
    cwd: str | os.PathLike[str] | None = None,
) -> Child:
    """Starts ``sys.executable -m MODULE ARGS`` (``module=None``: ``sys.executable ARGS``, e.g. a
    script) with ``env``, its output in ``log_dir/NAME.stdout`` and ``.stderr``."""
    argv = [sys.executable, *(["-m", module] if module else []), *args]
    return Child(argv, env=env, log_dir=Path(log_dir), name=name, cwd=Path(cwd) if cwd else None)


class ChildHost(_WithBlock):
    """What :class:`RosMaster` and ``tactile_grasp.ros2.harness.PrivateNetwork`` share: a
    folder (``root``: a temp dir of its own unless given), the environment of the children
    (``env``), and the children started through it, killed when it stops (before the host's
    own process, :meth:`_stop_host`)."""

    def __init__(self, root: str | os.PathLike[str] | None, prefix: str) -> None:
        self._own_root = root is None
        self.root = Path(tempfile.mkdtemp(prefix=prefix)) if root is None else Path(root)
        self.env: dict[str, str] = {}
        self._children: list[Child] = []

    def _adopt(self, child: Child) -> Child:
        self._children.append(child)
        return child

    def _stop_host(self) -> None:
        raise NotImplementedError

    def stop(self) -> None:
        """Kills the children started through it, then its own process; removes the temp dir
        it made."""
        for child in reversed(self._children):
            child.kill()
        self._children.clear()
        self._stop_host()
        if self._own_root:
            shutil.rmtree(self.root, ignore_errors=True)


class RosMaster(ChildHost):
    """``rosmaster --core`` on 127.0.0.1 and a free port, for the duration of a ``with`` block.

    Attributes (after start): ``port``, ``uri`` (``http://127.0.0.1:PORT``), ``root`` (a temp
    dir holding ``ros_home`` and the children's logs), ``env`` (the environment for nodes).
    """

    def __init__(self, *, startup_timeout: float = 15.0, root: str | os.PathLike[str] | None = None) -> None:
        super().__init__(root, "tg-ros1-")
        self.startup_timeout = startup_timeout
        self.port = 0
        self.uri = ""
        self._process: Child | None = None

    def start(self) -> RosMaster:
        """Starts the master and waits until it answers ``getPid``.

        Raises:
            RosUnavailableError: no ``rosmaster``. RuntimeError: it did not come up (retried on
            another port if the chosen one was taken meanwhile).
        """
        if shutil.which("rosmaster") is None:
            raise RosUnavailableError(INSTALL_HINT)
        ros_home = self.root / "ros_home"
        log_dir = ros_home / "log"
        log_dir.mkdir(parents=True, exist_ok=True)
        last_error = ""
        for _ in range(3):
            self.port = free_port()
            self.uri = f"http://{LOOPBACK}:{self.port}"
            env = {k: v for k, v in os.environ.items() if not k.startswith("ROS_")}
            env.update(
                ROS_MASTER_URI=self.uri,
                ROS_IP=LOOPBACK,
                ROS_HOME=str(ros_home),
                ROS_LOG_DIR=str(log_dir),
                # Children's Python output unbuffered, so a killed child's log is complete.
                PYTHONUNBUFFERED="1",
            )
            self.env = env
            self._process = Child(
                ["rosmaster", "--core", "-p", str(self.port)],
                env=env,
                log_dir=self.root,
                name="rosmaster",
            )
            try:
                self._wait_ready()
                return self
            except (RuntimeError, TimeoutError) as e:
                # Exited (the port was taken meanwhile) or silent: another port.
                last_error = str(e)
                self._process.kill()
        raise RuntimeError(f"rosmaster did not start: {last_error}")

    def _wait_ready(self) -> None:
        process = self._process
        assert process is not None
        proxy = xmlrpc.client.ServerProxy(self.uri)

        def answers() -> bool:
            try:
                reply: Any = proxy.getPid("/tg_harness")
            except OSError:
                return False
            code, _, pid = reply
            return code == 1 and pid == process.pid

        process.wait_for(answers, "an answer to getPid", self.startup_timeout, poll=0.05)

    @property
    def pid(self) -> int:
        """The rosmaster's process id."""
        assert self._process is not None, "not started"
        return self._process.pid

    def spawn(
        self,
        args: Sequence[str],
        *,
        name: str,
        env: Mapping[str, str] | None = None,
        module: str | None = "tactile_grasp.ros1",
        cwd: str | os.PathLike[str] | None = None,
    ) -> Child:
        """:func:`spawn` with this master's environment (plus ``env``), logs under
        ``root/logs``; the child is killed when the master stops at the latest."""
        return self._adopt(
            spawn(args, env={**self.env, **(env or {})}, log_dir=self.root / "logs", name=name, module=module, cwd=cwd)
        )

    def _stop_host(self) -> None:
        if self._process is not None:
            self._process.kill()
            self._process = None


@atexit.register
def _kill_leftovers() -> None:
    for child in list(_live_children):
        child.kill(grace=1.0)
