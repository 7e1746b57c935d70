#!/usr/bin/env python3
"""The ROS 2 estimator node at 1 kHz: every message answered, and the latency from a joint
state's arrival to its wrench published.

Plays ``--seconds`` of a simulated free motion of the Mico's 6 joints at ``--rate`` Hz into the
estimator node, from an rclpy publisher (``--echo``: from the Cyclone DDS peer, which also
receives every wrench back; it serialises in Python and falls below 1 kHz beside a load), with
a bias model trained on 20 s of free motion (``--kind``, the residual ensemble by default), all
inside a private network namespace with only loopback (root), and reports what was sent and at
what rate, what the node received and published (with ``--echo``, what came back), and the
node's latency
(arrival in its subscription callback to its last publication, p50 / p99 / max).

Fast DDS carries the messages over UDP on loopback here (``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``
for the node and the publisher); ``--shm`` keeps its default, shared memory between processes
of one machine, which drops best-effort messages when a burst outruns it (measured: 123 of 5000
at 1 kHz beside one busy process, none over UDP). ``--load N``
runs N busy processes beside it for the run (the loaded 2-core machine of docs/PERFORMANCE.md).

    sudo python3 scripts/ros2_rate.py --seconds 60 --load 2 --out rate.json

Needs the package with the ``ros2`` and ``test`` extras installed. Writes only into a temporary
folder and ``--out``.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import signal
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

WRENCH = "geometry_msgs/msg/WrenchStamped"
TOPIC = "/tactile_grasp_estimator/wrench"
#: The publisher stands for the arm's driver, which runs its loop at a high priority; the node
#: runs at the default niceness, sharing the cores with the load.
PEER_NICE = -10
#: The publisher's largest lag behind its schedule, s: 50 messages at 1 kHz.
MAX_LAG = 0.05


def play(episode: Path, rate_hz: float, out: Path) -> int:
    """The publisher (``--play``, a child inside the namespace): rclpy, whose messages are
    serialised in C, so that it keeps 1000 a second beside the load. On an absolute schedule; a
    late message is sent at once, the lag bounded by :data:`MAX_LAG` (then the schedule moves
    on), so the node's history of 100 messages is never outrun."""
    from tactile_grasp.ros2._rclpy import import_rclpy, set_stamp

    rclpy = import_rclpy()
    from sensor_msgs.msg import JointState

    rclpy.init()
    node = rclpy.create_node("tg_rate_player")
    pub = node.create_publisher(JointState, "/joint_states", 10)
    deadline = time.monotonic() + 30.0
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        time.sleep(0.02)
    time.sleep(0.5)
    ep = np.load(episode)
    names = [str(n) for n in ep["names"]]
    q, qd, tau = ep["q"].tolist(), ep["qd"].tolist(), ep["tau"].tolist()
    start_ns = time.time_ns()
    period = 1.0 / rate_hz
    t0 = time.monotonic()
    late: list[float] = []
    for k, t in enumerate(ep["t"]):
        due = t0 + k * period
        delay = due - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        elif -delay > MAX_LAG:
            t0 += -delay - MAX_LAG
        late.append(max(0.0, time.monotonic() - due))
        msg = JointState(name=names, position=q[k], velocity=qd[k], effort=tau[k])
        set_stamp(msg.header.stamp, start_ns + round(float(t) * 1e9))
        pub.publish(msg)
    seconds = time.monotonic() - t0
    ms = np.asarray(late) * 1e3
    out.write_text(json.dumps({
        "sent": len(late),
        "play_seconds": seconds,
        "late_ms": {"p50": float(np.percentile(ms, 50)), "p99": float(np.percentile(ms, 99)), "max": float(ms.max())},
    }))
    time.sleep(1.0)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def _busy(until: float) -> None:
    x = 0
    while time.monotonic() < until:
        x += 1


#: The bias model kinds ``--kind`` takes (the residual ensemble, the costliest to serve, by default).
KINDS = ("residual-mlp", "model-based", "full-state-mlp", "paper-mlp")


def measure(
    seconds: float,
    rate_hz: float = 1000.0,
    load: int = 0,
    echo: bool = False,
    shm: bool = False,
    kind: str = "residual-mlp",
) -> dict[str, Any]:
    """One run (see the module doc); the report as a dict."""
    transports = {} if shm else {"FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}
    import tactile_grasp as tg
    from tactile_grasp.ros2.harness import PrivateNetwork

    with tempfile.TemporaryDirectory(prefix="tg-ros2-rate-") as tmp:
        folder = Path(tmp)
        data = tg.Sim.collect_free_motion(20.0, seed=0)
        bias = tg.BiasModel.train(kind, data["q"], data["qd"], data["tau"], t=data["t"])
        bias.save(folder / "model.safetensors")
        motion = tg.Sim.collect_free_motion(seconds, seed=1, control_rate_hz=int(rate_hz))
        names = np.array(tg.Arm.mico().joint_names)
        np.savez(folder / "episode.npz", t=motion["t"], names=names, q=motion["q"], qd=motion["qd"], tau=motion["tau"])
        workers: list[multiprocessing.Process] = []
        with PrivateNetwork(root=folder / "net") as net:
            node = net.spawn(
                ["estimator", "--ros-args", "-p", f"model:={folder / 'model.safetensors'}",
                 "-p", f"rate_hz:={rate_hz}", "-p", f"summary:={folder / 'summary.json'}"],
                name="estimator",
                env=transports,
            )
            with node:
                until = time.monotonic() + seconds + 60.0
                workers = [multiprocessing.Process(target=_busy, args=(until,), daemon=True) for _ in range(load)]
                for w in workers:
                    w.start()
                try:
                    if echo:
                        player = net.spawn(
                            ["play", "--episode", str(folder / "episode.npz"), "--rate", str(rate_hz),
                             "--out", str(folder / "peer.json"), "--linger", "2", "--listen", f"{TOPIC}={WRENCH}"],
                            name="peer",
                            module="tactile_grasp.ros2.dds_peer",
                            nice=PEER_NICE,
                        )
                    else:
                        player = net.spawn(
                            [__file__, "--play", str(folder / "episode.npz"), "--rate", str(rate_hz),
                             "--out", str(folder / "peer.json")],
                            name="player",
                            module=None,
                            nice=PEER_NICE,
                            env=transports,
                        )
                    code = player.wait(seconds * 2 + 60.0)
                    node.signal(signal.SIGINT)
                    node.wait(30.0)
                finally:
                    for w in workers:
                        w.terminate()
                        w.join()
                if code != 0:
                    raise RuntimeError(f"the publisher failed ({code})\n{player.output()}\n{node.output()}")
            peer_result = json.loads((folder / "peer.json").read_text())
            summary = json.loads((folder / "summary.json").read_text())
    sent = peer_result["sent"]
    answered = len(peer_result["received"][TOPIC]) if echo else None
    return {
        "seconds": seconds,
        "rate_hz": rate_hz,
        "joints": len(names),
        "model_kind": kind,
        "load_processes": load,
        "fast_dds_transports": "default (shared memory and UDP)" if shm else "UDPv4",
        "sent": sent,
        "node_received": summary["counts"]["received"],
        "node_published": summary["counts"]["published"],
        "wrenches_back_at_peer": answered,
        "dropped": sent - summary["counts"]["received"],
        "latency_ms": summary["latency_ms"],
        "peer_rate_hz": sent / peer_result["play_seconds"],
        "peer_schedule_late_ms": peer_result["late_ms"],
    }


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seconds", type=float, default=60.0)
    p.add_argument("--rate", type=float, default=1000.0)
    p.add_argument("--load", type=int, default=0, help="busy processes beside the run")
    p.add_argument("--kind", choices=KINDS, default=KINDS[0], help="the bias model the node serves (default residual-mlp)")
    p.add_argument("--echo", action="store_true", help="the peer also receives every wrench back (costs it CPU)")
    p.add_argument("--shm", action="store_true", help="Fast DDS's default transports (shared memory between processes)")
    p.add_argument("--out", type=Path, default=None, help="the report as JSON")
    p.add_argument("--play", type=Path, default=None, help=argparse.SUPPRESS)
    a = p.parse_args()
    if a.play is not None:
        return play(a.play, a.rate, a.out)
    report = measure(a.seconds, a.rate, a.load, a.echo, a.shm, a.kind)
    text = json.dumps(report, indent=2)
    print(text)
    if a.out is not None:
        a.out.write_text(text + "\n")
    return 0 if report["dropped"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
