"""The ROS 1 test harness's own rules, without ROS: the skip and the CI failure of
require_ros1, the listening-address check the loopback test relies on, and the cleanup of child
processes with their own children."""

from __future__ import annotations

import os
import socket
import sys
import time

import pytest

from tactile_grasp.ros1 import harness


@pytest.fixture
def no_rosmaster(monkeypatch):
    real = harness.shutil.which
    monkeypatch.setattr(harness.shutil, "which", lambda name: None if name == "rosmaster" else real(name))


def test_require_ros1_skips_loudly_outside_ci(no_rosmaster, monkeypatch):
    monkeypatch.delenv("CI", raising=False)
    with pytest.warns(RuntimeWarning, match="ROS 1 tests SKIPPED.*scripts/install-ros1.sh"):
        with pytest.raises(pytest.skip.Exception, match="scripts/install-ros1.sh"):
            harness.require_ros1()


def test_require_ros1_fails_under_ci(no_rosmaster, monkeypatch):
    monkeypatch.setenv("CI", "true")
    with pytest.raises(pytest.fail.Exception, match="CI=true.*scripts/install-ros1.sh"):
        harness.require_ros1()


def test_ros_master_refuses_to_start_without_rosmaster(no_rosmaster, tmp_path):
    with pytest.raises(harness.RosUnavailableError, match="install-ros1.sh"):
        harness.RosMaster(root=tmp_path).start()


@pytest.mark.parametrize("host", ["127.0.0.1", "0.0.0.0"])
def test_listening_addresses_reads_the_bound_address(host):
    with socket.socket() as s:
        s.bind((host, 0))
        port = s.getsockname()[1]
        assert harness.listening_addresses(port) == []
        s.listen()
        assert harness.listening_addresses(port) == [host]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A zombie (exited, not yet reaped by its parent) counts as gone.
    with open(f"/proc/{pid}/stat") as f:
        return f.read().split(")")[-1].split()[0] != "Z"


def test_a_child_dies_with_its_own_children(tmp_path):
    pid_file = tmp_path / "grandchild.pid"
    script = (
        "import subprocess, sys, time; "
        "p = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(60)']); "
        f"open({str(pid_file)!r}, 'w').write(str(p.pid)); time.sleep(60)"
    )
    with harness.spawn(
        ["-c", script], env=dict(os.environ), log_dir=tmp_path, name="parent", module=None
    ) as child:
        child.wait_for(lambda: pid_file.exists() and pid_file.read_text(), "the grandchild's pid", 10.0)
        grandchild = int(pid_file.read_text())
        assert _alive(child.pid) and _alive(grandchild)
    assert child.returncode is not None
    deadline = time.monotonic() + 5.0
    while _alive(grandchild) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _alive(grandchild)


def test_a_child_that_exits_early_is_reported_with_its_output(tmp_path):
    with harness.spawn(
        ["-c", "import sys; print('boom', file=sys.stderr); sys.exit(3)"],
        env=dict(os.environ),
        log_dir=tmp_path,
        name="early",
        module=None,
    ) as child:
        with pytest.raises(RuntimeError, match="(?s)exited with 3.*boom"):
            child.wait_for_file(tmp_path / "never", timeout=10.0)
    assert sys.executable in child.argv
