"""The ROS 2 nodes against an independent ROS 2 peer, in a private network namespace.

Every process runs inside one network namespace whose only interface is loopback
(tactile_grasp.ros2.harness.PrivateNetwork: ``unshare -n`` as root, children through
``nsenter -n``), so no DDS traffic leaves the machine. The nodes are rclpy on Fast DDS (the PyPI
wheels); the peer (``python -m tactile_grasp.ros2.dds_peer``) is Eclipse Cyclone DDS's own
Python binding speaking raw DDS, with the ROS 2 names and IDL types written by hand; the type
hashes come from an rclpy probe in its own process (``ros2_graph_probe.py``: what discovery
read from the publications' USER_DATA) and are compared with what ``rosbags`` computes from the
message definitions.

- confinement: the namespace has no interface but lo; a participant inside does not see one on
  the machine's own network (and does see one inside);
- the estimator node on 7 s of a simulated grasp's joint states at 1 kHz: every message
  answered (none dropped), its wrench and sigma equal to ``tactile_grasp.estimate``'s on the same
  messages within 1e-9, the contact event at the same time, the frames, types and hashes;
- any arm: a 7-joint model of the Panda (its URDF stored in the model file) served by the same
  node: wrenches in the Panda's hand frame, equal to ``estimate``'s; a joint state missing a
  joint is rejected naming it;
- the closed loop: the simulated arm, the controller node and the peer listening: the grasp is
  a tactile success graded against the arm's truth (``grade_live``), as in-process.

Under ``CI=true`` these tests run or fail; elsewhere, without the ``ros2`` extra or root, they
skip saying what is missing. Every wait is bounded; the harness kills every process.
"""

from __future__ import annotations

import json
import signal
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import tactile_grasp as tg
from conftest import JOINT_STATE_DEF, documented
from ros_fixtures import GRASP_TIMEOUT, STARTUP_TIMEOUT, mico_model, started
from test_live_estimator import PANDA_BASE, PANDA_HAND, PANDA_URDF, panda, panda_free_motion, save_panda_model
from tactile_grasp.ros1 import live
from tactile_grasp.ros1.harness import Child
from tactile_grasp.ros2.harness import PrivateNetwork, require_ros2

mcap_ros2_writer = pytest.importorskip("mcap_ros2.writer")

PROBE = Path(__file__).with_name("ros2_graph_probe.py")
#: The demo's scene and seed (as the ROS 1 tests).
OBJECT = "soda_can_backstop"
SEED = 0
#: Seconds of the simulated grasp the peer plays: the approach, the tare and the contact (at
#: 5.8 s) in 7000 messages.
EPISODE_SECONDS = 7.0
WRENCH = "geometry_msgs/msg/WrenchStamped"
ESTIMATOR = "/tactile_grasp_estimator"
CONTROLLER = "/tactile_grasp_controller"
#: Seconds the simulated arm runs on after the controller's exit.
HOLD_AFTER_EXIT = 3.0


@pytest.fixture(scope="module")
def net() -> Iterator[PrivateNetwork]:
    yield from started(require_ros2, PrivateNetwork)


@dataclass(frozen=True)
class Setup:
    folder: Path
    model: Path
    bias: tg.BiasModel
    episode: Path


@pytest.fixture(scope="module")
def setup(tmp_path_factory: pytest.TempPathFactory) -> Setup:
    """A physics-baseline model from 20 s of free motion, and the joint states of the demo's
    grasp simulated in-process at 1 kHz (the first EPISODE_SECONDS)."""
    folder = tmp_path_factory.mktemp("ros2-setup")
    trained = mico_model(folder)
    ctrl = tg.TactileController(trained.bias, rate_hz=1000.0)
    tg.Sim(OBJECT, SEED, control_rate_hz=1000).run_grasp(ctrl, max_time=EPISODE_SECONDS, record=folder / "grasp.mcap")
    js = tg.read_joint_states(folder / "grasp.mcap")
    n = round(EPISODE_SECONDS * 1000)
    np.savez(
        folder / "episode.npz",
        t=js["t"][:n],
        names=np.array(js["joint_names"]),
        q=js["q"][:n],
        qd=js["qd"][:n],
        tau=js["tau"][:n],
    )
    return Setup(folder, trained.model, trained.bias, folder / "episode.npz")


def rosbags_hash(type_name: str) -> str:
    """The RIHS01 type hash of ``type_name`` as ``rosbags`` computes it from the definitions."""
    from rosbags.typesys import Stores, get_typestore

    return str(get_typestore(Stores.ROS2_KILTED).hash_rihs01(type_name))


def graph_probe(net: PrivateNetwork, out: Path, topics: dict[str, str]) -> Child:
    args = [str(PROBE), "--out", str(out), "--timeout", str(STARTUP_TIMEOUT)]
    for topic, type_name in topics.items():
        args += ["--expect", f"{topic}={type_name}"]
    return net.spawn(args, name=f"probe-{out.stem}", module=None)


def assert_types_and_hashes(found: dict[str, list[dict[str, str]]], topics: dict[str, str], node: str) -> None:
    for topic, type_name in topics.items():
        endpoints = [e for e in found[topic] if e["node"] == node.strip("/")]
        assert endpoints, (topic, found[topic])
        for e in endpoints:
            assert e["type"] == type_name, (topic, e)
            assert e["hash"] == rosbags_hash(type_name), (topic, e)


def write_bag(path: Path, episode: Path, stamps_ns: list[int]) -> None:
    """The messages the peer sent, as a ROS 2 bag (the official mcap_ros2 writer)."""
    ep = np.load(episode)
    names = [str(n) for n in ep["names"]]
    with open(path, "wb") as f:
        w = mcap_ros2_writer.Writer(f)
        schema = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE_DEF)
        for k, ns in enumerate(stamps_ns):
            msg = {
                "header": {"stamp": {"sec": ns // 10**9, "nanosec": ns % 10**9}, "frame_id": ""},
                "name": names,
                "position": [float(v) for v in ep["q"][k]],
                "velocity": [float(v) for v in ep["qd"][k]],
                "effort": [float(v) for v in ep["tau"][k]],
            }
            w.write_message("/joint_states", schema, msg, log_time=ns, sequence=k)
        w.finish()


# -- confinement ----------------------------------------------------------------------------------


def test_the_namespace_has_only_loopback_and_sees_nothing_outside(net: PrivateNetwork, tmp_path: Path) -> None:
    assert net.interfaces() == ["lo"]
    routes = net.run(["ip", "-o", "addr"]).stdout
    assert "127.0.0.1" in routes and all(" lo " in line for line in routes.splitlines()), routes
    # A participant outside, on the machine's own network namespace, restricted to localhost so
    # that the test itself sends nothing further; and the same inside, as a control.
    outside_env = {**net.env, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    topic_out, topic_in = "/confinement/outside", "/confinement/inside"
    outside = Child(
        [sys.executable, str(PROBE), "--publish", topic_out, "--duration", "15", "--out", str(tmp_path / "o.json")],
        env=outside_env,
        log_dir=tmp_path,
        name="outside",
    )
    inside = net.spawn(
        [str(PROBE), "--publish", topic_in, "--duration", "15", "--out", str(tmp_path / "i.json")],
        name="inside",
        module=None,
    )
    with outside, inside:
        seen_in = net.spawn([str(PROBE), "--expect", f"{topic_in}={WRENCH}", "--timeout", "10", "--out", str(tmp_path / "a.json")], name="a", module=None)
        assert seen_in.wait(20) == 0, seen_in.output()
        seen_out = net.spawn([str(PROBE), "--expect", f"{topic_out}={WRENCH}", "--timeout", "4", "--out", str(tmp_path / "b.json")], name="b", module=None)
        assert seen_out.wait(20) == 1, seen_out.output()
    assert json.loads((tmp_path / "a.json").read_text())[topic_in]
    assert json.loads((tmp_path / "b.json").read_text()) == {}


# -- the estimator --------------------------------------------------------------------------------

ESTIMATOR_TOPICS = {
    f"{ESTIMATOR}/wrench": WRENCH,
    f"{ESTIMATOR}/wrench_base": WRENCH,
    f"{ESTIMATOR}/wrench_sigma": WRENCH,
    f"{ESTIMATOR}/external_torque": "sensor_msgs/msg/JointState",
    f"{ESTIMATOR}/events": "std_msgs/msg/String",
}


def serve(
    net: PrivateNetwork, folder: Path, model: Path, episodes: list[Path], seconds: float, params: list[str], probe: bool
) -> dict[str, Any]:
    """The documented estimator command on ``model`` (plus ``params``), fed by the peer the
    joint states of each episode in turn (at most ``seconds`` each), the peer listening to every
    output; with ``probe``, the graph probe beside. Returns each play's peer JSON by episode
    name, the summary, the node's output and (with ``probe``) the graph."""
    node = net.spawn(
        [*documented("ros2-estimator", "tactile_grasp.ros2", model=model), *params, "-p", f"summary:={folder / 'summary.json'}"],
        name=f"estimator-{folder.name}",
    )
    with node:
        prober = graph_probe(net, folder / "graph.json", ESTIMATOR_TOPICS) if probe else None
        listen = [a for t, ty in ESTIMATOR_TOPICS.items() for a in ("--listen", f"{t}={ty}")]
        for episode in episodes:
            peer = net.spawn(
                ["play", "--episode", str(episode), "--out", str(folder / f"{episode.stem}.json"), "--linger", "2", *listen],
                name=f"peer-{episode.stem}",
                module="tactile_grasp.ros2.dds_peer",
            )
            assert peer.wait(STARTUP_TIMEOUT + 2 * seconds) == 0, peer.output() + node.output()
        if prober is not None:
            assert prober.wait(STARTUP_TIMEOUT) == 0, prober.output()
        node.signal(signal.SIGINT)
        assert node.wait(10) == 0, node.output()
    served = {
        "peers": {e.stem: json.loads((folder / f"{e.stem}.json").read_text()) for e in episodes},
        "summary": json.loads((folder / "summary.json").read_text()),
        "output": node.output(),
        "folder": folder,
    }
    if probe:
        served["graph"] = json.loads((folder / "graph.json").read_text())
    return served


@pytest.fixture(scope="module")
def estimated(net: PrivateNetwork, setup: Setup, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    served = serve(net, tmp_path_factory.mktemp("estimator"), setup.model, [setup.episode], EPISODE_SECONDS, [], probe=True)
    return {**served, "peer": served["peers"][setup.episode.stem]}


def test_every_joint_state_is_answered_none_dropped(estimated: dict[str, Any]) -> None:
    peer, summary = estimated["peer"], estimated["summary"]
    sent = peer["sent"]
    assert sent == round(EPISODE_SECONDS * 1000)
    for topic in (f"{ESTIMATOR}/wrench", f"{ESTIMATOR}/wrench_base", f"{ESTIMATOR}/wrench_sigma", f"{ESTIMATOR}/external_torque"):
        assert len(peer["received"][topic]) == sent, topic
    assert summary["counts"] == {"received": sent, "published": sent, "ignored": 0, "rejected": 0}
    assert summary["latency_ms"]["p50"] < 5.0, summary["latency_ms"]


def test_the_live_wrench_equals_estimate_on_the_same_messages(estimated: dict[str, Any], setup: Setup) -> None:
    peer = estimated["peer"]
    bag = estimated["folder"] / "sent.mcap"
    write_bag(bag, setup.episode, peer["sent_stamps_ns"])
    offline = tg.estimate(bag, setup.model)
    rows = {(r[0] * 10**9 + r[1]): r for r in peer["received"][f"{ESTIMATOR}/wrench"]}
    sigma = {(r[0] * 10**9 + r[1]): r for r in peer["received"][f"{ESTIMATOR}/wrench_sigma"]}
    stamps = peer["sent_stamps_ns"]
    live_wrench = np.array([rows[ns][3:] for ns in stamps])
    live_sigma = np.array([sigma[ns][3:] for ns in stamps])
    np.testing.assert_allclose(live_wrench, offline["wrench_filtered"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(live_sigma, offline["sigma_hand"], rtol=0, atol=1e-9)
    # Not a comparison of zeros: the contact's force is in the episode.
    assert np.abs(offline["wrench_filtered"][:, :3]).max() > 1.0
    hand = tg.Arm.mico().tip_link
    assert {rows[ns][2] for ns in stamps} == {hand}
    base = {r[2] for r in peer["received"][f"{ESTIMATOR}/wrench_base"]}
    assert base == {tg.Arm.mico().base_link}
    events = [json.loads(r[0]) for r in peer["received"][f"{ESTIMATOR}/events"]]
    assert [e["kind"] for e in events] == [e["kind"] for e in offline["events"]] and events
    for got, want in zip(events, offline["events"]):
        assert abs(got["t"] - want["t"]) < 1e-9
    torques = peer["received"][f"{ESTIMATOR}/external_torque"]
    assert torques[0][2] == list(tg.Arm.mico().joint_names)


def test_the_estimator_topics_have_ros2s_type_names_and_hashes(estimated: dict[str, Any]) -> None:
    assert_types_and_hashes(estimated["graph"], ESTIMATOR_TOPICS, ESTIMATOR)
    # The hash of WrenchStamped as ROS 2 (Jazzy, Kilted) publishes it, stated.
    assert rosbags_hash(WRENCH).startswith("RIHS01_8dc3deaf")


# -- any arm: the Panda ----------------------------------------------------------------------------

#: Seconds of the Panda's joint states the peer plays (the tare, then a push from 1.2 s), and
#: the messages it then sends without panda_joint7.
PANDA_SECONDS = 2.0
PANDA_MISSING = 20


def panda_episode(path: Path, n: int, names: list[str], push_from: int | None = None) -> Path:
    data = panda_free_motion(n, push_from=push_from)
    k = len(names)
    np.savez(path, t=data["t"], names=np.array(names), q=data["q"][:, :k], qd=data["qd"][:, :k], tau=data["tau"][:, :k])
    return path


@pytest.fixture(scope="module")
def panda_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return save_panda_model(tmp_path_factory.mktemp("panda") / "panda.safetensors")


@pytest.fixture(scope="module")
def panda_estimated(net: PrivateNetwork, panda_model: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """The documented estimator command on the Panda's model, given the Panda's URDF and links
    too (the override, matching the model's), fed by the peer: PANDA_SECONDS of joint states,
    then PANDA_MISSING without panda_joint7."""
    folder = tmp_path_factory.mktemp("panda-estimator")
    names = panda().joint_names
    episode = panda_episode(folder / "episode.npz", round(PANDA_SECONDS * 1000), names, push_from=1200)
    missing = panda_episode(folder / "missing.npz", PANDA_MISSING, names[:6])
    arm = ["-p", f"urdf:={PANDA_URDF}", "-p", f"base_link:={PANDA_BASE}", "-p", f"tip_link:={PANDA_HAND}"]
    served = serve(net, folder, panda_model, [episode, missing], PANDA_SECONDS, arm, probe=False)
    return {**served, "peer": served["peers"]["episode"], "missing": served["peers"]["missing"], "episode": episode}


def test_a_seven_joint_model_is_served_in_its_own_arms_frames(panda_estimated: dict[str, Any], panda_model: Path) -> None:
    peer, summary = panda_estimated["peer"], panda_estimated["summary"]
    sent, missing = peer["sent"], panda_estimated["missing"]["sent"]
    assert sent == round(PANDA_SECONDS * 1000) and missing == PANDA_MISSING
    received = peer["received"][f"{ESTIMATOR}/wrench"]
    assert len(received) == sent
    assert {r[2] for r in received} == {PANDA_HAND}
    assert {r[2] for r in peer["received"][f"{ESTIMATOR}/wrench_base"]} == {PANDA_BASE}
    torques = peer["received"][f"{ESTIMATOR}/external_torque"]
    assert torques[-1][2] == panda().joint_names and len(torques[-1][5]) == 7
    # The same rows as estimate on the same messages, finite, and the push is in them.
    bag = panda_estimated["folder"] / "sent.mcap"
    write_bag(bag, panda_estimated["episode"], peer["sent_stamps_ns"])
    offline = tg.estimate(bag, panda_model)
    rows = {(r[0] * 10**9 + r[1]): r for r in received}
    live = np.array([rows[ns][3:] for ns in peer["sent_stamps_ns"]])
    assert np.all(np.isfinite(live))
    np.testing.assert_allclose(live, offline["wrench_filtered"], rtol=0, atol=1e-9)
    assert np.abs(live[:1100, :3]).max() < 0.1 < np.abs(live[-1, :3]).max()
    # The joint states without panda_joint7 are rejected by name, each, and change nothing.
    assert summary["counts"] == {"received": sent + missing, "published": sent, "ignored": 0, "rejected": missing}
    assert "joint panda_joint7 is missing" in panda_estimated["output"]


def test_the_estimators_arm_parameters_are_all_three_and_the_models_arm(panda_model: Path) -> None:
    """What the node refuses at start (exit 2, the message on stderr as the cases of
    test_bad_parameters_are_refused_naming_them), checked in this process: the node's own
    build_estimator, without a ROS graph."""
    from tactile_grasp.ros2.estimator import build_estimator

    settings = {"model": str(panda_model), "urdf": str(PANDA_URDF), "base_link": "", "tip_link": "",
                "params": "default", "tare_time": -1.0, "rate_hz": 1000.0}
    with pytest.raises(tg.InputError, match="parameter 'base_link': required with 'urdf'"):
        build_estimator(settings)
    wrong_chain = {**settings, "base_link": PANDA_BASE, "tip_link": "panda_link8"}
    with pytest.raises(tg.ModelError, match=r"tip link 'panda_hand'\), not to robot 'panda' \(7 joints, base link 'panda_link0', tip link 'panda_link8'\)"):
        build_estimator(wrong_chain)
    est = build_estimator({**settings, "base_link": PANDA_BASE, "tip_link": PANDA_HAND})
    assert est.hand_link == PANDA_HAND and len(est.joint_names) == 7
    assert build_estimator({**settings, "urdf": ""}).joint_names == est.joint_names


# -- the closed loop ------------------------------------------------------------------------------

CONTROLLER_TOPICS = {
    f"{CONTROLLER}/wrench": WRENCH,
    f"{CONTROLLER}/events": "std_msgs/msg/String",
    "/velocity_controller/commands": "std_msgs/msg/Float64MultiArray",
    "/finger_controller/commands": "std_msgs/msg/Float64MultiArray",
}


@pytest.fixture(scope="module")
def closed_loop(net: PrivateNetwork, setup: Setup, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    folder = tmp_path_factory.mktemp("closed-loop")
    # The documented commands: the arm's truth is {out}/truth.json, the controller's {out}.
    out, truth = folder / "out", folder / "truth.json"
    arm = net.spawn(
        [*documented("ros2-sim-arm", "tactile_grasp.ros2", object=OBJECT, out=folder), "-p", f"seed:={SEED}"],
        name="sim-arm",
    )
    with arm:
        probe = graph_probe(net, folder / "graph.json", {**CONTROLLER_TOPICS, "/joint_states": "sensor_msgs/msg/JointState"})
        controller = net.spawn(
            documented("ros2-controller", "tactile_grasp.ros2", model=setup.model, out=out),
            name="controller",
        )
        with controller:
            # The Cyclone peer joins once the loop runs (the approach lasts 6 s): Fast DDS asks
            # a newly discovered Cyclone endpoint for its type, rejects Cyclone's answer for
            # types with sequences, and a node then discovering its arm meanwhile was seen to
            # miss it for 10 s (1 run in 5).
            controller.wait_for(lambda: "ticking" in controller.output(), "the first tick", STARTUP_TIMEOUT)
            assert probe.wait(STARTUP_TIMEOUT) == 0, probe.output()
            listen = [a for t, ty in CONTROLLER_TOPICS.items() for a in ("--listen", f"{t}={ty}")]
            peer = net.spawn(
                ["listen", "--out", str(folder / "peer.json"), "--max-time", str(GRASP_TIMEOUT), *listen],
                name="peer",
                module="tactile_grasp.ros2.dds_peer",
            )
            with peer:
                code = controller.wait(STARTUP_TIMEOUT + GRASP_TIMEOUT)
                peer.signal(signal.SIGTERM)
                assert peer.wait(10) == 0, peer.output() + controller.output()
        # The arm holds the can after the controller's exit, as a real one would: the
        # simulation's success needs 2 s of hold after the lift (tg-sim's HOLD_TIME), which
        # the controller's "lifted" (its own end) may leave short.
        time.sleep(HOLD_AFTER_EXIT)
        arm.signal(signal.SIGINT)
        assert arm.wait(20) == 0, arm.output()
    return {
        "code": code,
        "output": controller.output(),
        "summary": json.loads((out / "summary.json").read_text()),
        "truth": json.loads(truth.read_text()),
        "recording": out / "run.mcap",
        "peer": json.loads((folder / "peer.json").read_text()),
        "graph": json.loads((folder / "graph.json").read_text()),
    }


def test_the_grasp_through_ros2_is_a_tactile_success(closed_loop: dict[str, Any], setup: Setup) -> None:
    assert closed_loop["code"] == live.EXIT_FINAL, closed_loop["output"]
    summary = closed_loop["summary"]
    assert summary["fault"] is None and summary["node"]["end"] == "final", summary
    # The loop ran as ros2_control's does, under SCHED_FIFO 50 (the tests run as root), with
    # the ROS 1 node's watchdog of two periods.
    assert summary["node"]["scheduler"] == "SCHED_FIFO 50", summary["node"]
    assert summary["node"]["settings"]["watchdog_periods"] == 2.0
    outcome = tg.grade_live(closed_loop["truth"], summary, closed_loop["recording"])
    assert outcome["tactile_success"], outcome
    assert not outcome["false_contact"] and not outcome["closing_on_air"]
    assert max(closed_loop["truth"]["trace"]["object_rise"]) > 0.03
    ctrl = tg.TactileController(setup.bias, live.resolve_params("default", "regulated"), rate_hz=100.0)
    in_process = tg.Sim(OBJECT, seed=SEED, control_rate_hz=100).run_grasp(ctrl)["outcome"]
    assert in_process["tactile_success"]
    f_live, f_sim = outcome["window_true"][2], in_process["window_true"][2]
    assert abs(f_live - f_sim) <= 0.1 * abs(f_sim), (f_live, f_sim)


def test_the_commands_reach_the_peer_bounded_and_ending_at_zero(closed_loop: dict[str, Any]) -> None:
    received = closed_loop["peer"]["received"]
    velocities = [r[1] for r in received["/velocity_controller/commands"]]
    limits = np.asarray(tg.Arm.mico().velocity_limits)
    assert len(velocities) > 100
    assert all(len(v) == 6 and np.all(np.isfinite(v)) and np.all(np.abs(v) <= limits + 1e-12) for v in velocities)
    assert any(np.any(v) for v in velocities) and not np.any(velocities[-1])
    fingers = [r[1] for r in received["/finger_controller/commands"]]
    assert all(len(f) == 2 for f in fingers) and max(f[0] for f in fingers) > 0.1
    kinds = [json.loads(r[0])["kind"] for r in received[f"{CONTROLLER}/events"]]
    assert "contact" in kinds and "grasped" in kinds, kinds
    assert len(received[f"{CONTROLLER}/wrench"]) > 100


def test_the_controller_and_arm_topics_have_ros2s_type_names_and_hashes(closed_loop: dict[str, Any]) -> None:
    graph = closed_loop["graph"]
    assert_types_and_hashes(graph, {k: v for k, v in CONTROLLER_TOPICS.items() if k.startswith(CONTROLLER)}, CONTROLLER)
    assert_types_and_hashes(graph, {k: v for k, v in CONTROLLER_TOPICS.items() if "_controller/" in k and not k.startswith(CONTROLLER)}, CONTROLLER)
    assert_types_and_hashes(graph, {"/joint_states": "sensor_msgs/msg/JointState"}, "/tactile_grasp_sim_arm")


# -- the rate script ------------------------------------------------------------------------------


def test_the_rate_script_runs_short_with_none_dropped(net: PrivateNetwork) -> None:
    """scripts/ros2_rate.py, whose 60 s run at 1 kHz gives docs/PERFORMANCE.md's figures, for 2 s."""
    import importlib.util

    path = Path(__file__).resolve().parents[2] / "scripts" / "ros2_rate.py"
    spec = importlib.util.spec_from_file_location("ros2_rate", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    report = module.measure(2.0, echo=True)
    assert report["sent"] == 2000 and report["dropped"] == 0, report
    assert report["node_published"] == 2000 and report["wrenches_back_at_peer"] == 2000, report
    assert 0.0 < report["latency_ms"]["p50"] <= report["latency_ms"]["p99"] <= report["latency_ms"]["max"]


def test_bad_parameters_are_refused_naming_them(net: PrivateNetwork, tmp_path: Path) -> None:
    cases = [
        (["estimator"], "parameter 'model'"),
        (["controller", "--ros-args", "-p", f"model:={tmp_path / 'm.safetensors'}", "-p", f"out:={tmp_path}", "-p", "rule:=sideways"], "parameter 'rule'"),
        (["controller", "--ros-args", "-p", "model:=x", "-p", f"out:={tmp_path}", "-p", "watchdog_periods:=0.5"], "parameter 'watchdog_periods'"),
        (["controller", "--ros-args", "-p", "model:=x", "-p", f"out:={tmp_path}", "-p", "thread_priority:=100"], "parameter 'thread_priority'"),
        (["sim-arm"], "parameter 'object'"),
        (["sim-arm", "--ros-args", "-p", "object:=soda_can", "-p", "thread_priority:=-1"], "thread priority -1 is outside 0..99"),
        (["sim-arm", "--ros-args", "-p", "object:=no_such_object"], "no_such_object"),
    ]
    children = [net.spawn(args, name=f"refused-{k}") for k, (args, _) in enumerate(cases)]
    for child, (_, message) in zip(children, cases):
        with child:
            assert child.wait(STARTUP_TIMEOUT) == live.EXIT_REFUSED, child.output()
            assert message in child.output(), child.output()
