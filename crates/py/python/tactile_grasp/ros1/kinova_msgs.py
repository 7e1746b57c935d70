"""The ``kinova_msgs`` messages that the live node and the simulated driver exchange, defined
at run time from their ``.msg`` and ``.action`` text.

``kinova_msgs`` is not packaged outside a catkin workspace. ROS 1 matches message types by name
and by the MD5 sum of their definition (comments and whitespace stripped), so classes generated
with ``genpy.dynamic`` from the same field lists as Kinova's files
(``kinova_msgs/msg/JointVelocity.msg``, ``JointAngles.msg``, ``FingerPosition.msg``,
``action/SetFingersPosition.action`` in ``Kinovarobotics/kinova-ros``) talk to a real
``kinova_driver``. The action's seven messages are expanded as ``genmsg`` expands any
``.action`` file.

Use :func:`messages` (it imports ROS 1 on first call)::

    msgs = messages()
    velocity = msgs.JointVelocity(joint1=10.0)     # deg/s
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from tactile_grasp.ros1._ros import import_rospy

#: Field lists of Kinova's files (kinova-ros, noetic-devel).
_JOINT7 = "".join(f"float32 joint{i}\n" for i in range(1, 8))
_FINGERS = "float32 finger1\nfloat32 finger2\nfloat32 finger3\n"

_HEADER = """uint32 seq
time stamp
string frame_id
"""
_GOAL_ID = """time stamp
string id
"""
_GOAL_STATUS = """GoalID goal_id
uint8 status
uint8 PENDING         = 0
uint8 ACTIVE          = 1
uint8 PREEMPTED       = 2
uint8 SUCCEEDED       = 3
uint8 ABORTED         = 4
uint8 REJECTED        = 5
uint8 PREEMPTING      = 6
uint8 RECALLING       = 7
uint8 RECALLED        = 8
uint8 LOST            = 9
string text
"""

_ACTION = "kinova_msgs/SetFingersPosition"

# Each message's own text, by full name; genmsg's expansion of SetFingersPosition.action.
_DEFINITIONS = {
    "kinova_msgs/JointVelocity": _JOINT7,
    "kinova_msgs/JointAngles": _JOINT7,
    "kinova_msgs/FingerPosition": _FINGERS,
    f"{_ACTION}Goal": "FingerPosition fingers\n",
    f"{_ACTION}Result": "FingerPosition fingers\n",
    f"{_ACTION}Feedback": "FingerPosition fingers\n",
    f"{_ACTION}ActionGoal": (
        "Header header\nactionlib_msgs/GoalID goal_id\nSetFingersPositionGoal goal\n"
    ),
    f"{_ACTION}ActionResult": (
        "Header header\nactionlib_msgs/GoalStatus status\nSetFingersPositionResult result\n"
    ),
    f"{_ACTION}ActionFeedback": (
        "Header header\nactionlib_msgs/GoalStatus status\nSetFingersPositionFeedback feedback\n"
    ),
    f"{_ACTION}Action": (
        "SetFingersPositionActionGoal action_goal\n"
        "SetFingersPositionActionResult action_result\n"
        "SetFingersPositionActionFeedback action_feedback\n"
    ),
    "std_msgs/Header": _HEADER,
    "actionlib_msgs/GoalID": _GOAL_ID,
    "actionlib_msgs/GoalStatus": _GOAL_STATUS,
}

_SEPARATOR = "=" * 80


def _concatenated(core: str) -> str:
    """The message text genpy.dynamic takes: the core type's, then every other's."""
    parts = [_DEFINITIONS[core]]
    for name, text in _DEFINITIONS.items():
        if name != core:
            parts.append(f"{_SEPARATOR}\nMSG: {name}\n{text}")
    return "\n".join(parts)


@dataclass(frozen=True)
class KinovaMessages:
    """The generated classes: instances are ordinary genpy messages."""

    JointVelocity: Any
    JointAngles: Any
    FingerPosition: Any
    SetFingersPositionAction: Any
    SetFingersPositionGoal: Any
    SetFingersPositionResult: Any
    SetFingersPositionFeedback: Any


_cache: KinovaMessages | None = None


def messages() -> KinovaMessages:
    """The ``kinova_msgs`` classes (generated once per process).

    Raises:
        RosUnavailableError: ROS 1 is not installed.
    """
    global _cache
    if _cache is None:
        import_rospy()
        import genpy.dynamic

        generated: dict[str, Any] = {}
        for core in ("kinova_msgs/JointVelocity", f"{_ACTION}Action"):
            generated.update(genpy.dynamic.generate_dynamic(core, _concatenated(core)))
        _cache = KinovaMessages(
            JointVelocity=generated["kinova_msgs/JointVelocity"],
            JointAngles=generated["kinova_msgs/JointAngles"],
            FingerPosition=generated["kinova_msgs/FingerPosition"],
            SetFingersPositionAction=generated[f"{_ACTION}Action"],
            SetFingersPositionGoal=generated[f"{_ACTION}Goal"],
            SetFingersPositionResult=generated[f"{_ACTION}Result"],
            SetFingersPositionFeedback=generated[f"{_ACTION}Feedback"],
        )
    return _cache
