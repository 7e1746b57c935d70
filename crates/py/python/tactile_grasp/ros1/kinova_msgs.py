"""The ``kinova_msgs`` messages that the live node and the simulated driver exchange, defined
at run time from their ``.msg`` and ``.action`` text.

``kinova_msgs`` is not packaged outside a catkin workspace. ROS 1 matches message types by name
and by the MD5 sum of their definition (comments and whitespace stripped), so classes generated
with ``genpy.dynamic`` from the same field lists as Kinova's files
(``kinova_msgs/msg/JointVelocity.msg``, ``JointAngles.msg``, ``FingerPosition.msg``,
``action/SetFingersPosition.action``, ``srv/Start.srv``, ``Stop.srv``, ``HomeArm.srv`` in
``Kinovarobotics/kinova-ros``) talk to a real ``kinova_driver``. The action's seven messages are
expanded as ``genmsg`` expands any ``.action`` file; a service is its request and response
messages plus the service's MD5 sum, which ``genmsg`` computes from the two definitions.

Use :func:`messages` (it imports ROS 1 on first call)::

    msgs = messages()
    velocity = msgs.JointVelocity(joint1=10.0)     # deg/s
    rospy.ServiceProxy("/m1n6s200_driver/in/stop", msgs.Stop)()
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

# The services' request and response fields (kinova_msgs/srv/*.srv: no request fields).
_SERVICES = {
    "kinova_msgs/Start": ("", "string start_result\n"),
    "kinova_msgs/Stop": ("", "string stop_result\n"),
    "kinova_msgs/HomeArm": ("", "string homearm_result\n"),
}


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
    Start: Any
    Stop: Any
    HomeArm: Any


def _service(name: str, request: str, response: str) -> Any:
    """A service class as rospy takes it (``_type``, ``_md5sum``, ``_request_class``,
    ``_response_class``), like genpy's generated ``srv`` modules."""
    import genmsg
    import genmsg.gentools
    import genmsg.msg_loader
    import genpy.dynamic

    classes = {}
    for part, text in (("Request", request), ("Response", response)):
        classes.update(genpy.dynamic.generate_dynamic(f"{name}{part}", text))
    context = genmsg.MsgContext.create_default()
    spec = genmsg.msg_loader.load_srv_from_string(context, f"{request}---\n{response}", name)
    genmsg.msg_loader.load_depends(context, spec, {})
    return type(
        name.split("/")[1],
        (),
        {
            "_type": name,
            "_md5sum": genmsg.gentools.compute_md5(context, spec),
            "_request_class": classes[f"{name}Request"],
            "_response_class": classes[f"{name}Response"],
        },
    )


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
            **{name.split("/")[1]: _service(name, *fields) for name, fields in _SERVICES.items()},
        )
    return _cache
