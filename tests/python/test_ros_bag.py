"""ROS 2 bags from Python: read_joint_states, read_recording and estimate on a bag of
sensor_msgs/msg/JointState as the Kinova driver logs it, written here with the official
mcap-ros2-support writer (an encoder independent of tactile_grasp's)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

import tactile_grasp as tg

from conftest import JOINT_STATE_DEF, TOPIC, free_motion

mcap_ros2_writer = pytest.importorskip("mcap_ros2.writer")

EPOCH_NS = 1_765_324_800_000_000_000  # 2025-12-10 UTC
ARM = [f"m1n6s200_joint_{i}" for i in range(1, 7)]
FINGERS = ["m1n6s200_joint_finger_1", "m1n6s200_joint_finger_2"]


def write_bag(path: Path, data: dict[str, np.ndarray], *, extra_string_topic: bool = False) -> None:
    """Joint states at the samples of `data`, finger joints included and the order rotated from
    message to message; optionally a std_msgs/msg/String topic beside them."""
    with open(path, "wb") as f:
        w = mcap_ros2_writer.Writer(f)
        js = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE_DEF)
        text = w.register_msgdef("std_msgs/msg/String", "string data\n")
        names = ARM + FINGERS
        for k, t in enumerate(data["t"]):
            stamp = EPOCH_NS + round(t * 1e9)
            order = np.roll(np.arange(8), k)
            pos = np.concatenate([data["q"][k], [0.3, 0.3]])
            vel = np.concatenate([data["qd"][k], [0.0, 0.0]])
            eff = np.concatenate([data["tau"][k], [0.05, -0.05]])
            msg = {
                "header": {"stamp": {"sec": stamp // 10**9, "nanosec": stamp % 10**9}, "frame_id": ""},
                "name": [names[i] for i in order],
                "position": [float(pos[i]) for i in order],
                "velocity": [float(vel[i]) for i in order],
                "effort": [float(eff[i]) for i in order],
            }
            w.write_message(TOPIC, js, msg, log_time=stamp + 2_000_000, sequence=k)
            if extra_string_topic and k % 100 == 0:
                w.write_message("/chatter", text, {"data": "hi"}, log_time=stamp, sequence=k)
        w.finish()


@pytest.fixture
def free(arm: tg.Arm) -> dict[str, np.ndarray]:
    # Without the inertial torque: the offline estimator, like the controller, is built for
    # quasi-static contact and does not subtract M(q) qdd, and these sinusoids accelerate at up
    # to 15 rad/s^2, which would read as a contact.
    return free_motion(arm, n=1500, inertia=False)


def test_joint_states_come_back_by_name(tmp_path: Path, free: dict[str, np.ndarray]) -> None:
    bag = tmp_path / "free.mcap"
    write_bag(bag, free)
    d = tg.read_joint_states(bag)
    assert d["topic"] == TOPIC
    assert d["joint_names"] == ARM
    np.testing.assert_array_equal(d["q"], free["q"])
    np.testing.assert_array_equal(d["qd"], free["qd"])
    np.testing.assert_array_equal(d["tau"], free["tau"])
    np.testing.assert_allclose(d["t"], free["t"], atol=1e-9)
    assert d["start_ns"] == EPOCH_NS and d["time"] == "header" and d["time_note"] is None
    assert tg.read_joint_states(bag, time="log")["start_ns"] == EPOCH_NS + 2_000_000
    # The raw columns, as the message has them.
    raw = tg.read_recording(bag)[TOPIC]
    assert raw["name[0]"][0] == ARM[0]  # message 0 in URDF order
    assert raw["name[0]"][1] == FINGERS[1]  # message 1 rotated by one
    assert raw["header.stamp.sec"][0] == EPOCH_NS // 10**9
    info = tg.recording_info(bag)
    assert info["clock"] == "wall"
    assert info["topics"][TOPIC]["schema_name"] == "sensor_msgs/msg/JointState"
    assert info["topics"][TOPIC]["decodable"]
    with pytest.raises(tg.InputError, match="'time'"):
        tg.read_joint_states(bag, time="wall")


def test_undecodable_channels_raise_instead_of_reading_empty(
    tmp_path: Path, free: dict[str, np.ndarray]
) -> None:
    bag = tmp_path / "two_topics.mcap"
    write_bag(bag, free, extra_string_topic=True)
    with pytest.raises(tg.FileFormatError, match="/chatter.*std_msgs/msg/String"):
        tg.read_recording(bag)
    only = tg.read_recording(bag, topics=[TOPIC])
    assert list(only) == [TOPIC] and len(only[TOPIC]["t"]) == len(free["t"])
    assert not tg.recording_info(bag)["topics"]["/chatter"]["decodable"]
    with pytest.raises(tg.InputError, match="/chatter.*std_msgs/msg/String"):
        tg.read_joint_states(bag, topic="/chatter")
    ros1 = tmp_path / "old.bag"
    ros1.write_bytes(b"#ROSBAG V2.0\n")
    with pytest.raises(tg.FileFormatError, match="rosbags-convert"):
        tg.read_recording(ros1)


def test_estimate_a_bag(tmp_path: Path, arm: tg.Arm, free: dict[str, np.ndarray]) -> None:
    bag = tmp_path / "session.mcap"
    write_bag(bag, free)
    model = tg.BiasModel.train("model-based", free["q"], free["qd"], free["tau"], remove_inertia=False)
    out = tmp_path / "est"
    est = tg.estimate(bag, model, params="default", out=out)
    n = len(free["t"])
    assert est["wrench_hand"].shape == (n, 6) and est["sigma_hand"].shape == (n, 6)
    assert est["contact"].dtype == np.bool_ and est["contact"].shape == (n,)
    assert est["rate_hz"] == pytest.approx(1000.0)
    assert est["tare_samples"] == 200  # default.toml: 0.2 s at 1 kHz
    # The zero is per joint, N m: the tare, as the tracking moved it until the first contact.
    assert est["tare_torques"].shape == (6,) and np.isfinite(est["tare_torques"]).all()
    assert np.abs(est["tare_torques"]).max() > 0.0
    # Free motion with a calibration fitted to it: no contact and a small wrench over the first
    # half (a model-based fit to 1.5 s of data is too poor to stay under the evidence threshold
    # to the end: it reads a contact in the last samples, so only the half that the push below
    # relies on is asserted).
    half = n // 2
    assert not est["contact"][:half].any()
    assert all(e["t"] >= free["t"][half] for e in est["events"])
    assert np.abs(est["wrench_filtered"][200:half, :3]).max() < 2.0
    assert (out / "estimate.csv").exists()
    info = tg.recording_info(out / "estimate.mcap")
    assert info["clock"] == "wall"
    assert info["topics"]["/wrench/estimated"]["count"] == n
    # A model file works as well as a BiasModel.
    path = tmp_path / "m.safetensors"
    model.save(path)
    again = tg.estimate(bag, path)
    np.testing.assert_array_equal(again["wrench_hand"], est["wrench_hand"])
    # A calibration that is 5 N m off on joint 2 reads as contact, after the tare.
    wrong = dict(free)
    wrong["tau"] = free["tau"].copy()
    wrong["tau"][n // 2 :, 1] += 5.0
    write_bag(tmp_path / "push.mcap", wrong)
    pushed = tg.estimate(tmp_path / "push.mcap", model)
    assert [e["kind"] for e in pushed["events"]][:1] == ["contact"]
    # Confirmed once the contact test has held for the default hold time (0.05 s) after the step.
    hold = tg.ControllerParams().to_dict()["closing"]["contact_hold_time"]
    assert hold > 0.0
    assert pushed["events"][0]["t"] == pytest.approx(free["t"][n // 2] + hold, abs=0.01)


# Plausibility of real logs (issue 34, item 4).


def write_stamped(
    path: Path,
    n: int,
    *,
    stamp_ns: Callable[[int], tuple[int, int]] | None = None,
    log_ns: Callable[[int], int] | None = None,
    effort: Callable[[int], list[float]] | None = None,
    names: Callable[[int], list[str]] | None = None,
) -> None:
    """`n` joint states of the Mico's six joints at 1 kHz (log time), with the header stamps
    `(sec, nanosec)`, efforts and names of message k given."""
    with open(path, "wb") as f:
        w = mcap_ros2_writer.Writer(f)
        js = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE_DEF)
        for k in range(n):
            t = EPOCH_NS + k * 1_000_000
            sec, nsec = stamp_ns(k) if stamp_ns else (t // 10**9, t % 10**9)
            eff = effort(k) if effort else [0.5 + 0.01 * ((k + j) % 5) for j in range(6)]
            msg = {
                "header": {"stamp": {"sec": sec, "nanosec": nsec}, "frame_id": ""},
                "name": names(k) if names else ARM,
                "position": [0.1 * j + 1e-4 * k for j in range(6)],
                "velocity": [0.1] * 6,
                "effort": eff,
            }
            w.write_message(TOPIC, js, msg, log_time=log_ns(k) if log_ns else t, sequence=k)
        w.finish()


def test_implausible_logs_raise_naming_the_topic_and_the_fix(tmp_path: Path, free: dict[str, np.ndarray]) -> None:
    bag = tmp_path / "b.mcap"
    # Microseconds read as nanoseconds: the old reader ran the estimator at 1 MHz.
    write_stamped(bag, 300, stamp_ns=lambda k: (1_765_324_800, k * 1000))
    with pytest.raises(tg.FileFormatError, match=f"{TOPIC}.*sampling rate.*time=\"log\""):
        tg.read_joint_states(bag)
    assert tg.read_joint_states(bag, time="log")["t"][-1] == pytest.approx(0.299)
    # Partly zero stamps, a joint named twice.
    write_stamped(bag, 300, stamp_ns=lambda k: (0, 0) if k % 2 else (1_765_324_800, k * 1_000_000))
    with pytest.raises(tg.FileFormatError, match="150 of its 300 header stamps are zero"):
        tg.read_joint_states(bag)
    write_stamped(bag, 30, names=lambda k: ARM[:5] + [ARM[0]] if k == 7 else ARM)
    with pytest.raises(tg.FileFormatError, match=f"{TOPIC}: message 7 .* names joint {ARM[0]} twice"):
        tg.read_joint_states(bag)
    # All-zero efforts (kinova-ros's old placeholder): refused before estimating and training.
    write_stamped(bag, 300, effort=lambda k: [0.0] * 6)
    model = tg.BiasModel.train("model-based", free["q"], free["qd"], free["tau"], remove_inertia=False)
    with pytest.raises(tg.InputError, match="effort of joint m1n6s200_joint_1 is 0 N m.*kinova-ros.*tau_J"):
        tg.estimate(bag, model)
    zeros = np.zeros_like(free["tau"])
    with pytest.raises(tg.InputError, match="the training set: the effort of joint m1n6s200_joint_1 is 0 N m"):
        tg.BiasModel.train("model-based", free["q"], free["qd"], zeros, remove_inertia=False)
    # 1e6 N m, which `train` refuses, is refused by `estimate` too.
    write_stamped(bag, 300, effort=lambda k: [1e6 if k == 9 else 0.5 + 0.01 * k] * 6)
    with pytest.raises(tg.InputError, match="tau of joint m1n6s200_joint_1 at sample 9 is 1000000 N m"):
        tg.estimate(bag, model)


def test_truncated_logs_warn_and_empty_ones_raise(tmp_path: Path, free: dict[str, np.ndarray]) -> None:
    bag = tmp_path / "cut.mcap"
    big = free_motion(tg.Arm.mico(), n=20_000, inertia=False)
    write_bag(bag, big)
    size = bag.stat().st_size
    with open(bag, "r+b") as f:
        f.truncate(size // 2)
    with pytest.warns(tg.TruncatedInputWarning, match=rf"cut.mcap is truncated: read \d+ of its {size // 2} bytes"):
        d = tg.read_joint_states(bag)
    assert 0 < len(d["t"]) < 20_000
    with pytest.warns(tg.TruncatedInputWarning):
        tg.read_recording(bag)
    assert issubclass(tg.TruncatedInputWarning, tg.LogWarning) and issubclass(tg.LogWarning, UserWarning)
    # Nothing readable: an error, not an empty dict.
    with open(bag, "r+b") as f:
        f.truncate(80)  # the header record (8 + 9 + 53 bytes) and 10 bytes of the next
    with pytest.raises(tg.FileFormatError, match="holds no complete message"):
        tg.read_recording(bag)
    assert tg.recording_info(bag)["truncated"] is not None  # still described


def test_a_rosbag2_directory_is_read_as_its_metadata_lists_it(tmp_path: Path, free: dict[str, np.ndarray]) -> None:
    run = tmp_path / "run"
    run.mkdir()
    write_bag(run / "z_0.mcap", free)
    write_bag(run / "a_stray.mcap", free)
    (run / "metadata.yaml").write_text(
        "rosbag2_bagfile_information:\n  storage_identifier: mcap\n  relative_file_paths:\n    - z_0.mcap\n"
    )
    with pytest.warns(tg.LogWarning, match="a_stray.mcap"):
        d = tg.read_joint_states(run)
    assert len(d["t"]) == len(free["t"])
    (run / "metadata.yaml").write_text(
        "rosbag2_bagfile_information:\n  relative_file_paths: [z_0.mcap, z_1.mcap]\n"
    )
    with pytest.raises(tg.MissingFileError, match="lists z_1.mcap, which does not exist"):
        tg.read_joint_states(run)
