"""A rospy client of the simulated kinova-ros driver for tests/python/test_ros1_driver.py, run as
its own process (rospy allows one node per process, and each test module has its own master).

    python ros1_client.py PLAN.json OUT.json

PLAN.json: ``{"robot_name": "m1n6s200", "steps": [...]}``, each step one of

- ``{"op": "listen", "seconds": S}``
- ``{"op": "stream", "joint": J, "deg_s": V, "rate": HZ, "seconds": S}``: JointVelocity at HZ
  (absolute deadlines), joint J (1-based) at V deg/s (``"nan"`` allowed), the others 0
- ``{"op": "service", "name": "stop" | "start" | "home_arm"}``
- ``{"op": "fingers", "goal": [f1, f2, f3], "timeout": S}``: one goal, waits for its result
- ``{"op": "fingers_preempt", "first": [...], "second": [...], "after": S, "timeout": S}``
- ``{"op": "param", "name": NAME}``: a parameter under the driver's namespace

While the plan runs it records every ``out/joint_state`` (receive time, stamp, position,
velocity, effort), ``out/joint_torques`` and ``out/tool_wrench``; OUT.json holds them and each
step's times (ROS time = wall time, s) and results. Every wait is bounded.
"""

from __future__ import annotations

import json
import sys
import threading
import time
from pathlib import Path

from tactile_grasp.ros1._ros import import_rospy
from tactile_grasp.ros1.kinova import DriverNames
from tactile_grasp.ros1.kinova_msgs import messages

rospy = import_rospy()
import actionlib  # noqa: E402
from actionlib_msgs.msg import GoalStatus  # noqa: E402
from geometry_msgs.msg import WrenchStamped  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

CONNECT_TIMEOUT = 10.0


class Recorder:
    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.names: list[str] | None = None
        self.joint_states: list[list] = []
        self.joint_torques: list[list] = []
        self.tool_wrench: list[list] = []

    def on_joint_state(self, m: JointState) -> None:
        with self.lock:
            self.names = list(m.name)
            self.joint_states.append(
                [rospy.get_time(), m.header.stamp.to_sec(), list(m.position), list(m.velocity), list(m.effort)]
            )

    def on_torques(self, m) -> None:
        with self.lock:
            self.joint_torques.append([rospy.get_time(), *(getattr(m, f"joint{i}") for i in range(1, 8))])

    def on_wrench(self, m: WrenchStamped) -> None:
        f, t = m.wrench.force, m.wrench.torque
        with self.lock:
            self.tool_wrench.append([m.header.stamp.to_sec(), m.header.frame_id, [f.x, f.y, f.z, t.x, t.y, t.z]])


def wait_until(predicate, what: str, timeout: float = CONNECT_TIMEOUT) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise TimeoutError(what)
        time.sleep(0.01)


def goal_of(msgs, fingers):
    return msgs.SetFingersPositionGoal(fingers=msgs.FingerPosition(*[float(f) for f in fingers]))


def main(plan_path: str, out_path: str) -> int:
    plan = json.loads(Path(plan_path).read_text())
    names = DriverNames(plan.get("robot_name", "m1n6s200"))
    msgs = messages()
    rospy.init_node(f"tg_test_client_{names.robot_name}", disable_signals=True)
    rec = Recorder()
    rospy.Subscriber(names.joint_state, JointState, rec.on_joint_state, queue_size=1000, tcp_nodelay=True)
    rospy.Subscriber(names.joint_torques, msgs.JointAngles, rec.on_torques, queue_size=1000)
    rospy.Subscriber(names.tool_wrench, WrenchStamped, rec.on_wrench, queue_size=1000)
    velocity = rospy.Publisher(names.joint_velocity, msgs.JointVelocity, queue_size=1000, tcp_nodelay=True)
    wait_until(lambda: len(rec.joint_states) > 0, "no joint state")
    wait_until(lambda: velocity.get_num_connections() > 0, "the driver did not subscribe to in/joint_velocity")
    services = {
        "stop": msgs.Stop,
        "start": msgs.Start,
        "home_arm": msgs.HomeArm,
    }
    results = []
    for step in plan["steps"]:
        op = step["op"]
        r: dict = {"op": op, "start": rospy.get_time()}
        if op == "listen":
            time.sleep(step["seconds"])
        elif op == "stream":
            value = float(step["deg_s"])
            command = msgs.JointVelocity(
                **{f"joint{i}": (value if i == step["joint"] else 0.0) for i in range(1, 8)}
            )
            period = 1.0 / step["rate"]
            count = round(step["seconds"] * step["rate"])
            sent = []
            deadline = time.monotonic()
            for _ in range(count):
                delay = deadline - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                # Stamped before the publication: the driver may take the command and stamp
                # its period before this process runs again, and no command may be seen taken
                # before it was sent.
                sent.append(rospy.get_time())
                velocity.publish(command)
                deadline += period
            r["sent"] = sent
        elif op == "service":
            name = names.service(step["name"])
            rospy.wait_for_service(name, timeout=CONNECT_TIMEOUT)
            response = rospy.ServiceProxy(name, services[step["name"]])()
            r["response"] = {k: getattr(response, k) for k in response.__slots__}
        elif op == "fingers":
            client = actionlib.SimpleActionClient(names.fingers_action, msgs.SetFingersPositionAction)
            if not client.wait_for_server(rospy.Duration(CONNECT_TIMEOUT)):
                raise TimeoutError("no finger action server")
            client.send_goal(goal_of(msgs, step["goal"]))
            r["finished"] = client.wait_for_result(rospy.Duration(step["timeout"]))
            r["state"] = client.get_state()
            result = client.get_result()
            r["result"] = (
                None
                if result is None
                else [result.fingers.finger1, result.fingers.finger2, result.fingers.finger3]
            )
        elif op == "fingers_preempt":
            client = actionlib.ActionClient(names.fingers_action, msgs.SetFingersPositionAction)
            if not client.wait_for_server(rospy.Duration(CONNECT_TIMEOUT)):
                raise TimeoutError("no finger action server")
            first = client.send_goal(goal_of(msgs, step["first"]))
            time.sleep(step["after"])
            second = client.send_goal(goal_of(msgs, step["second"]))
            terminal = (
                GoalStatus.SUCCEEDED,
                GoalStatus.ABORTED,
                GoalStatus.PREEMPTED,
                GoalStatus.REJECTED,
                GoalStatus.RECALLED,
            )
            deadline = time.monotonic() + step["timeout"]
            while time.monotonic() < deadline and not all(
                g.get_goal_status() in terminal for g in (first, second)
            ):
                time.sleep(0.02)
            r["first"] = first.get_goal_status()
            r["second"] = second.get_goal_status()
        elif op == "param":
            r["value"] = rospy.get_param(names.parameter(step["name"]), None)
        else:
            raise ValueError(f"unknown op {op!r}")
        r["end"] = rospy.get_time()
        results.append(r)
    with rec.lock:
        out = {
            "names": rec.names,
            "joint_states": rec.joint_states,
            "joint_torques": rec.joint_torques,
            "tool_wrench": rec.tool_wrench,
            "steps": results,
        }
    Path(out_path).write_text(json.dumps(out))
    rospy.signal_shutdown("plan done")
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))
