"""A rospy node for the live node's tests: it timestamps what the live node sends and can stop it.

    python tests/python/ros1_probe.py --robot-name NAME --node NODE --out FILE.jsonl
        [--joint-states] [--stop-after S --stop-by topic|service] [--max-time S]

One JSON line per received message, flushed at once (a test reads the file while it grows):
``{"topic": "velocity", "t": RECEIVE_TIME, "v": [deg/s x 7]}`` for ``in/joint_velocity``,
``{"topic": "joint_state", "t": ..., "stamp": ...}`` for ``out/joint_state`` (with
``--joint-states``: a second 100 Hz subscription makes the receive times of the first noisier),
``{"topic": "status", "t": ..., "status": ...}`` for the node's ``~status``; ``{"topic":
"ready"}`` once subscribed, ``{"topic": "stop", "t": ..., "by": ...}`` when it stopped the node.
Receive times are ``rospy.get_time()`` (the clock of the stamps) taken first thing in each
callback. With ``--stop-after S`` it stops the node through its ``~stop`` topic or service S
seconds after the first non-zero velocity. It exits on SIGTERM or after ``--max-time``.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
import time

from tactile_grasp.ros1 import kinova
from tactile_grasp.ros1._ros import import_rospy
from tactile_grasp.ros1.kinova_msgs import messages


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--robot-name", default="m1n6s200")
    parser.add_argument("--node", default="/tactile_grasp_live")
    parser.add_argument("--out", required=True)
    parser.add_argument("--joint-states", action="store_true")
    parser.add_argument("--stop-after", type=float, default=None)
    parser.add_argument("--stop-by", choices=("topic", "service"), default="topic")
    parser.add_argument("--max-time", type=float, default=120.0)
    args = parser.parse_args()

    rospy = import_rospy()
    import sensor_msgs.msg as sensor_msgs
    import std_msgs.msg as std_msgs
    import std_srvs.srv as std_srvs

    names = kinova.DriverNames(args.robot_name)
    out = open(args.out, "w", buffering=1)
    lock = threading.Lock()
    done = threading.Event()
    moving_since: list[float] = []

    def write(record: dict) -> None:
        with lock:
            out.write(json.dumps(record) + "\n")

    def on_velocity(msg) -> None:
        t = rospy.get_time()
        v = [getattr(msg, f"joint{i}") for i in range(1, 8)]
        write({"topic": "velocity", "t": t, "v": v})
        if not moving_since and any(x != 0.0 for x in v):
            moving_since.append(t)

    def on_joint_state(msg) -> None:
        write({"topic": "joint_state", "t": rospy.get_time(), "stamp": msg.header.stamp.to_sec()})

    def on_status(msg) -> None:
        write({"topic": "status", "t": rospy.get_time(), "status": msg.data})

    signal.signal(signal.SIGTERM, lambda *_: done.set())
    rospy.init_node("ros1_probe", disable_signals=True, anonymous=True)
    rospy.Subscriber(names.joint_velocity, messages().JointVelocity, on_velocity, tcp_nodelay=True)
    if args.joint_states:
        rospy.Subscriber(names.joint_state, sensor_msgs.JointState, on_joint_state, tcp_nodelay=True)
    rospy.Subscriber(f"{args.node}/status", std_msgs.String, on_status)
    stop_pub = rospy.Publisher(f"{args.node}/stop", std_msgs.Empty, queue_size=1, latch=True)
    write({"topic": "ready", "t": rospy.get_time()})

    deadline = time.monotonic() + args.max_time
    stopped = False
    while not done.wait(0.01) and time.monotonic() < deadline:
        if args.stop_after is None or stopped or not moving_since:
            continue
        if rospy.get_time() - moving_since[0] < args.stop_after:
            continue
        sent = rospy.get_time()
        if args.stop_by == "topic":
            stop_pub.publish(std_msgs.Empty())
        else:
            rospy.wait_for_service(f"{args.node}/stop", timeout=5.0)
            reply = rospy.ServiceProxy(f"{args.node}/stop", std_srvs.Trigger)()
            if not reply.success:
                print(f"the stop service answered {reply}", file=sys.stderr)
                return 1
        write({"topic": "stop", "t": sent, "by": args.stop_by})
        stopped = True
    rospy.signal_shutdown("probe done")
    with lock:
        out.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
