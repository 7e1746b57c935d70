"""An rclpy probe of the ROS 2 graph, run as its own process by tests/python/test_ros2.py.

``--expect TOPIC=TYPE`` (repeated): waits until every topic has a publisher of another process,
then writes, per topic, each publisher's node, type name and type hash as discovery reported them
(rmw_fastrtps reads the hash from the publication's USER_DATA, ``typehash=RIHS01_...;``). The
probe subscribes to each topic with its type first: Fast DDS then knows the type locally and
never asks the peers for it (Cyclone's answer for types with sequences is one Fast DDS rejects,
after which it ignores that type's endpoints).
``--publish TOPIC``: meanwhile publishes ``geometry_msgs/msg/WrenchStamped`` on it at 20 Hz (a
participant for the confinement test to see or not). Ends after ``--timeout`` s at most, or
``--duration`` s when only publishing.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import time
from pathlib import Path


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--expect", action="append", default=[])
    p.add_argument("--publish", default=None)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--timeout", type=float, default=20.0)
    p.add_argument("--duration", type=float, default=0.0)
    a = p.parse_args()

    from tactile_grasp.ros2._rclpy import import_rclpy

    rclpy = import_rclpy()
    from geometry_msgs.msg import WrenchStamped

    rclpy.init()
    name = f"tg_graph_probe_{os.getpid()}"
    node = rclpy.create_node(name)
    pub = node.create_publisher(WrenchStamped, a.publish, 10) if a.publish else None
    expected = dict(item.split("=", 1) for item in a.expect)
    for topic, type_name in expected.items():
        package, _, message = type_name.split("/")
        msg_type = getattr(importlib.import_module(f"{package}.msg"), message)
        node.create_subscription(msg_type, topic, lambda _m: None, 10)
    found: dict[str, list[dict[str, str]]] = {}
    deadline = time.monotonic() + (a.duration if not a.expect else a.timeout)
    next_pub = 0.0
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.01)
        if pub is not None and time.monotonic() >= next_pub:
            pub.publish(WrenchStamped())
            next_pub = time.monotonic() + 0.05
        if a.expect:
            for topic in expected:
                infos = [i for i in node.get_publishers_info_by_topic(topic) if i.node_name != name]
                # A publisher's node is named once its participant's ros_discovery_info arrived.
                if infos and all(i.node_name != "_NODE_NAME_UNKNOWN_" for i in infos):
                    found[topic] = [
                        {"node": i.node_name, "type": i.topic_type, "hash": str(i.topic_type_hash)} for i in infos
                    ]
            if len(found) == len(a.expect):
                break
    a.out.write_text(json.dumps(found))
    node.destroy_node()
    rclpy.try_shutdown()
    return 0 if len(found) == len(a.expect) else 1


if __name__ == "__main__":
    raise SystemExit(main())
