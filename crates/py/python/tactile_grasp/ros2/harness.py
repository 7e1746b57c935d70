"""ROS 2 nodes for tests, confined to a private network namespace with only loopback.

DDS discovers its peers by multicast on every interface it finds, so a test's participants would
announce themselves on the machine's network. :class:`PrivateNetwork` makes a network namespace
(``unshare -n``, root) whose only interface is ``lo`` (up, multicast on) and starts every child
inside it (``nsenter -n``): the nodes, the peer and the test's probes discover each other over
loopback and nothing else. The namespace lives as long as a holder process (``sleep``), killed
with the children when the ``with`` block ends::

    with PrivateNetwork() as net:
        with net.spawn(["estimator", "--ros-args", "-p", "model:=m.safetensors"], name="est") as est:
            ...

The children get their own ``ROS_DOMAIN_ID``, ``ROS_HOME`` and ``ROS_LOG_DIR`` and Fast DDS as
the middleware. :func:`require_ros2` is for pytest: a skip that says what is missing (the
``ros2`` extra, root for the namespace), or a failure under ``CI=true``.
"""

from __future__ import annotations

import os
import random
import shutil
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence

from tactile_grasp.ros1.harness import Child, ChildHost

#: What a machine without the test's ROS 2 needs.
INSTALL_HINT = (
    'the ros2 extra (pip install "tactile-grasp[ros2]"; scripts/test-python.sh installs it) and '
    "root for the private network namespace (unshare -n, ip, nsenter)"
)

#: Commands that set the namespace's loopback up for DDS: the address, and multicast, which
#: discovery needs and a new namespace's lo does not have.
_LOOPBACK_UP = "ip link set lo up && ip link set lo multicast on"


def ros2_available() -> tuple[bool, str]:
    """Whether the ROS 2 tests can run here: rclpy and the message wheels importable in a child
    interpreter (never in this one, which may have ROS 1's packages), cyclonedds for the peer,
    root, and ``unshare``, ``nsenter`` and ``ip`` on ``PATH``.

    Returns:
        ``(True, "")``, or ``(False, what is missing and how to get it)``.
    """
    for tool in ("unshare", "nsenter", "ip"):
        if shutil.which(tool) is None:
            return False, f"`{tool}` is not on PATH. Needs {INSTALL_HINT}"
    if os.geteuid() != 0:
        return False, f"not root: the private network namespace needs root. Needs {INSTALL_HINT}"
    probe = (
        "from tactile_grasp.ros2._rclpy import import_rclpy; import_rclpy(); "
        "import cyclonedds.domain, rosbags.typesys"
    )
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=60)
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["?"])[-1]
        return False, f"ROS 2 cannot be imported ({last}). Needs {INSTALL_HINT}"
    return True, ""


def require_ros2() -> None:
    """For a pytest fixture or test: returns when the ROS 2 tests can run; otherwise skips with
    the reason, or fails when ``CI=true``, where they must run."""
    import pytest

    ok, reason = ros2_available()
    if ok:
        return
    if os.environ.get("CI", "").lower() == "true":
        pytest.fail(f"CI=true and the ROS 2 tests cannot run: {reason}", pytrace=False)
    print(f"\n*** ROS 2 tests SKIPPED: {reason}", file=sys.stderr)
    pytest.skip(f"ROS 2 tests skipped: {reason}")


class PrivateNetwork(ChildHost):
    """A network namespace with only loopback, for the duration of a ``with`` block.

    Attributes (after start): ``pid`` (the holder process whose namespace the children join),
    ``root`` (a temp dir: the children's logs and ROS home), ``env`` (their environment).
    """

    def __init__(self, *, domain_id: int | None = None, root: str | os.PathLike[str] | None = None) -> None:
        super().__init__(root, "tg-ros2-")
        # 0..101 are the domain ids whose ports every DDS maps without clashes; a random one
        # keeps two namespaces' runs apart in the logs too.
        self.domain_id = random.randint(1, 100) if domain_id is None else domain_id
        self._holder: subprocess.Popen[bytes] | None = None

    @property
    def pid(self) -> int:
        """The holder's process id (its network namespace is the children's)."""
        assert self._holder is not None, "not started"
        return self._holder.pid

    def start(self) -> PrivateNetwork:
        """Makes the namespace and waits until its loopback is up.

        Raises:
            RuntimeError: ``unshare`` failed (not root?) or lo did not come up in 10 s.
        """
        self.root.mkdir(parents=True, exist_ok=True)
        ready = self.root / "netns-ready"
        ready.unlink(missing_ok=True)
        with open(self.root / "netns.stderr", "wb") as err:
            self._holder = subprocess.Popen(
                ["unshare", "-n", "sh", "-c", f"{_LOOPBACK_UP} && touch {ready} && exec sleep 3600"],
                stdout=subprocess.DEVNULL,
                stderr=err,
                start_new_session=True,
            )
        deadline = time.monotonic() + 10.0
        while not ready.exists():
            if self._holder.poll() is not None or time.monotonic() > deadline:
                err = (self.root / "netns.stderr").read_text(errors="replace").strip()
                self.stop()
                raise RuntimeError(f"the private network namespace did not come up: {err or 'timeout'}")
            time.sleep(0.01)
        interfaces = self.interfaces()
        if interfaces != ["lo"]:
            self.stop()
            raise RuntimeError(f"the private network namespace has interfaces {interfaces}, not only lo")
        ros_home = self.root / "ros_home"
        (ros_home / "log").mkdir(parents=True, exist_ok=True)
        env = {k: v for k, v in os.environ.items() if not k.startswith(("ROS_", "RMW_", "FASTDDS_", "CYCLONEDDS_"))}
        env.update(
            ROS_DOMAIN_ID=str(self.domain_id),
            ROS_HOME=str(ros_home),
            ROS_LOG_DIR=str(ros_home / "log"),
            RMW_IMPLEMENTATION="rmw_fastrtps_cpp",
            PYTHONUNBUFFERED="1",
        )
        self.env = env
        return self

    def interfaces(self) -> list[str]:
        """The names of the namespace's network interfaces (``ip -o link``)."""
        done = subprocess.run(self.command(["ip", "-o", "link"]), capture_output=True, text=True, timeout=10)
        return [line.split(":")[1].strip().split("@")[0] for line in done.stdout.splitlines() if ":" in line]

    def command(self, argv: Sequence[str]) -> list[str]:
        """``argv`` run inside the namespace."""
        return ["nsenter", "-t", str(self.pid), "-n", "--", *argv]

    def run(self, argv: Sequence[str], timeout: float = 10.0) -> subprocess.CompletedProcess[str]:
        """Runs ``argv`` inside the namespace to completion (output captured)."""
        return subprocess.run(self.command(argv), capture_output=True, text=True, timeout=timeout, env=self.env)

    def spawn(
        self,
        args: Sequence[str],
        *,
        name: str,
        module: str | None = "tactile_grasp.ros2",
        env: Mapping[str, str] | None = None,
        nice: int = 0,
    ) -> Child:
        """Starts ``python -m MODULE ARGS`` (``module=None``: ``python ARGS``, a script) inside
        the namespace, its output in ``root/logs/NAME.stdout`` and ``.stderr``; killed with its
        process group when its ``with`` block ends, when the namespace stops, or at exit.
        ``nice`` < 0 (root): a larger share of the CPU, as a control loop gets on a real arm's
        computer (``nice -n``)."""
        argv = [*(["nice", "-n", str(nice)] if nice else []), sys.executable, *(["-m", module] if module else []), *args]
        return self._adopt(Child(self.command(argv), env={**self.env, **(env or {})}, log_dir=self.root / "logs", name=name))

    def _stop_host(self) -> None:
        """The holder: the namespace goes with it."""
        if self._holder is not None:
            self._holder.kill()
            self._holder.wait()
            self._holder = None
