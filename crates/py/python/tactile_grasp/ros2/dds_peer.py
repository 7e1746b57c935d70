"""A ROS 2 peer that is not ROS 2: raw DDS through Eclipse Cyclone DDS's own Python binding.

The tests' independent implementation: another DDS (Cyclone, where the nodes' rclpy runs on Fast
DDS), no rclpy, the ROS 2 conventions spelled out by hand: the topic ``/x`` is the DDS topic
``rt/x`` and the message ``pkg/msg/T`` the IDL type ``pkg::msg::dds_::T_``. A reader matches a
writer only if both name the same type, so receiving a topic here checks the node's type name.

``python -m tactile_grasp.ros2.dds_peer play --episode E.npz --out R.json`` plays the joint states
of ``E.npz`` (``t`` s, ``names``, ``q``, ``qd``, ``tau``; stamped from ``--start-ns``) at
``--rate`` Hz on ``--topic`` and records what arrives on ``--listen`` topics (by ROS name and
type) into ``R.json``; ``listen`` only records. The play waits for a subscriber of the joint
states and for every listened topic's writer first (``--wait`` s at most).

Cyclone is told to match Fast DDS's endpoints by type name alone (:data:`CYCLONE_CONFIG`): it
rejects the XTypes type objects that Fast DDS 3 sends for types with sequences (JointState,
Float64MultiArray) and would then match nothing of them. ROS 2 itself matches by name (and the
type hash in the USER_DATA), so nothing a ROS 2 peer checks is lost.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np


#: Cyclone's configuration: ignore the type information of eProsima's (vendor 1.15) endpoints.
CYCLONE_CONFIG = "<Domain><Compatibility><IgnoreTypeInformation>1.15</IgnoreTypeInformation></Compatibility></Domain>"


def _row(type_name: str, msg: Any) -> list[Any]:
    """A received message as a JSON row."""
    if type_name == "geometry_msgs/msg/WrenchStamped":
        s, f, t = msg.header.stamp, msg.wrench.force, msg.wrench.torque
        return [s.sec, s.nanosec, msg.header.frame_id, f.x, f.y, f.z, t.x, t.y, t.z]
    if type_name == "sensor_msgs/msg/JointState":
        s = msg.header.stamp
        return [s.sec, s.nanosec, list(msg.name), list(msg.position), list(msg.velocity), list(msg.effort)]
    if type_name == "std_msgs/msg/String":
        return [msg.data]
    if type_name == "std_msgs/msg/Float64MultiArray":
        return [time.time(), list(msg.data)]
    raise ValueError(f"no row for {type_name}")


def _percentiles_ms(seconds: Sequence[float]) -> dict[str, float] | None:
    if not seconds:
        return None
    ms = np.asarray(seconds) * 1e3
    return {"p50": float(np.percentile(ms, 50)), "p99": float(np.percentile(ms, 99)), "max": float(ms.max()),
            "over_1ms": int(np.sum(ms > 1.0))}


class Peer:
    """One Cyclone DDS participant with a joint-state writer and readers of ROS topics."""

    def __init__(self, listen: Sequence[tuple[str, str]], joint_state_topic: str | None) -> None:
        from cyclonedds.core import Policy, Qos
        from cyclonedds.domain import DomainParticipant
        from cyclonedds.pub import DataWriter
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic
        from cyclonedds.util import duration

        os.environ.setdefault("CYCLONEDDS_URI", CYCLONE_CONFIG)
        from tactile_grasp.ros2 import _idl

        self.types = _idl.TYPES
        self.dp = DomainParticipant(int(os.environ.get("ROS_DOMAIN_ID", "0")))
        reliable = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(20000))
        self.readers: dict[str, tuple[str, Any]] = {}
        for topic, type_name in listen:
            t = Topic(self.dp, "rt" + topic, self.types[type_name])
            self.readers[topic] = (type_name, DataReader(self.dp, t, qos=reliable))
        self.received: dict[str, list[list[Any]]] = {topic: [] for topic, _ in listen}
        self.writer = None
        if joint_state_topic is not None:
            t = Topic(self.dp, "rt" + joint_state_topic, self.types["sensor_msgs/msg/JointState"])
            self.writer = DataWriter(self.dp, t, qos=Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(100)))

    def matched(self) -> bool:
        """A subscriber of the joint states (if any) and a writer for every listened topic."""
        if self.writer is not None and self.writer.get_publication_matched_status().current_count == 0:
            return False
        return all(r.get_subscription_matched_status().current_count > 0 for _, r in self.readers.values())

    def poll(self) -> None:
        """Takes what arrived on the listened topics."""
        for topic, (type_name, reader) in self.readers.items():
            for msg in reader.take(N=5000):
                # Cyclone hands state changes (a writer gone) as invalid samples: no data.
                if type(msg).__name__ == "InvalidSample":
                    continue
                self.received[topic].append(_row(type_name, msg))

    def write_joint_state(self, ns: int, names: Sequence[str], q: Any, qd: Any, tau: Any) -> None:
        jt = self.types["sensor_msgs/msg/JointState"]
        msg = jt(name=list(names), position=[float(v) for v in q], velocity=[float(v) for v in qd], effort=[float(v) for v in tau])
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
        assert self.writer is not None
        self.writer.write(msg)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m tactile_grasp.ros2.dds_peer")
    p.add_argument("mode", choices=("play", "listen"))
    p.add_argument("--episode", type=Path, help="play: the joint states (npz: t, names, q, qd, tau)")
    p.add_argument("--topic", default="/joint_states")
    p.add_argument("--rate", type=float, default=1000.0, help="play: messages per second")
    p.add_argument("--start-ns", type=int, default=0, help="play: the first stamp, ns (0: now)")
    p.add_argument("--listen", action="append", default=[], metavar="TOPIC=TYPE", help="a ROS topic and its ROS type")
    p.add_argument("--out", type=Path, required=True, help="what arrived, JSON")
    p.add_argument("--wait", type=float, default=20.0, help="s to wait for the matches")
    p.add_argument("--linger", type=float, default=1.0, help="s to keep listening after the play")
    p.add_argument("--max-time", type=float, default=120.0, help="listen: s at most")
    a = p.parse_args(argv)
    listen = [tuple(item.split("=", 1)) for item in a.listen]
    stop = {"now": False}
    signal.signal(signal.SIGTERM, lambda *_: stop.update(now=True))
    signal.signal(signal.SIGINT, lambda *_: stop.update(now=True))
    peer = Peer(listen, a.topic if a.mode == "play" else None)
    result: dict[str, Any] = {"matched": False, "sent": 0, "sent_stamps_ns": [], "late_ms": None}
    deadline = time.monotonic() + a.wait
    while not peer.matched() and time.monotonic() < deadline and not stop["now"]:
        time.sleep(0.02)
    result["matched"] = peer.matched()
    if a.mode == "play" and result["matched"]:
        ep = np.load(a.episode)
        names = [str(n) for n in ep["names"]]
        start_ns = a.start_ns or time.time_ns()
        period = 1.0 / a.rate
        due = started = time.monotonic()
        late: list[float] = []
        for k in range(len(ep["t"])):
            if stop["now"]:
                break
            delay = due - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            now = time.monotonic()
            late.append(now - due)
            # A late message moves the schedule on: never a burst to catch up.
            due = max(due, now) + period
            ns = start_ns + round(float(ep["t"][k]) * 1e9)
            peer.write_joint_state(ns, names, ep["q"][k], ep["qd"][k], ep["tau"][k])
            result["sent_stamps_ns"].append(ns)
            if k % 20 == 0 and peer.readers:
                peer.poll()
        result["sent"] = len(result["sent_stamps_ns"])
        result["play_seconds"] = time.monotonic() - started
        result["late_ms"] = _percentiles_ms(late)
        end = time.monotonic() + a.linger
        while time.monotonic() < end:
            peer.poll()
            time.sleep(0.01)
    elif a.mode == "listen":
        end = time.monotonic() + a.max_time
        while time.monotonic() < end and not stop["now"]:
            peer.poll()
            time.sleep(0.01)
    peer.poll()
    result["received"] = peer.received
    tmp = a.out.with_suffix(".tmp")
    tmp.write_text(json.dumps(result))
    tmp.replace(a.out)
    return 0 if result["matched"] else 1


if __name__ == "__main__":
    sys.exit(main())
