#!/usr/bin/env python3
"""The ROS 2 estimator node at 1 kHz: every message answered, and the latency from a joint
state's arrival to its wrench published.

Plays ``--seconds`` of a simulated free motion of the Mico's 6 joints at ``--rate`` Hz from the
Cyclone DDS peer into the estimator node (the physics-baseline model, 20 s of free motion), all
inside a private network namespace with only loopback (root), and reports what the peer sent and
at what rate, what the node received and published (with ``--echo``, what came back to the
peer: its Python deserialisation then costs the publisher's pacing), and the node's latency
(arrival in its subscription callback to its last publication, p50 / p99 / max). ``--load N``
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


def _busy(until: float) -> None:
    x = 0
    while time.monotonic() < until:
        x += 1


def measure(seconds: float, rate_hz: float = 1000.0, load: int = 0, echo: bool = False) -> dict[str, Any]:
    """One run (see the module doc); the report as a dict."""
    import tactile_grasp as tg
    from tactile_grasp.ros2.harness import PrivateNetwork

    with tempfile.TemporaryDirectory(prefix="tg-ros2-rate-") as tmp:
        folder = Path(tmp)
        data = tg.Sim.collect_free_motion(20.0, seed=0)
        bias = tg.BiasModel.train("model-based", data["q"], data["qd"], data["tau"], t=data["t"])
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
            )
            with node:
                until = time.monotonic() + seconds + 60.0
                workers = [multiprocessing.Process(target=_busy, args=(until,), daemon=True) for _ in range(load)]
                for w in workers:
                    w.start()
                try:
                    listen = ["--listen", f"{TOPIC}={WRENCH}"] if echo else []
                    peer = net.spawn(
                        ["play", "--episode", str(folder / "episode.npz"), "--rate", str(rate_hz),
                         "--out", str(folder / "peer.json"), "--linger", "2", *listen],
                        name="peer",
                        module="tactile_grasp.ros2.dds_peer",
                    )
                    code = peer.wait(seconds * 2 + 60.0)
                    node.signal(signal.SIGINT)
                    node.wait(30.0)
                finally:
                    for w in workers:
                        w.terminate()
                        w.join()
                if code != 0:
                    raise RuntimeError(f"the peer failed ({code})\n{peer.output()}\n{node.output()}")
            peer_result = json.loads((folder / "peer.json").read_text())
            summary = json.loads((folder / "summary.json").read_text())
    sent = peer_result["sent"]
    answered = len(peer_result["received"][TOPIC]) if echo else None
    return {
        "seconds": seconds,
        "rate_hz": rate_hz,
        "joints": len(names),
        "load_processes": load,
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
    p.add_argument("--echo", action="store_true", help="the peer also receives every wrench back (costs it CPU)")
    p.add_argument("--out", type=Path, default=None, help="the report as JSON")
    a = p.parse_args()
    report = measure(a.seconds, a.rate, a.load, a.echo)
    text = json.dumps(report, indent=2)
    print(text)
    if a.out is not None:
        a.out.write_text(text + "\n")
    return 0 if report["dropped"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
