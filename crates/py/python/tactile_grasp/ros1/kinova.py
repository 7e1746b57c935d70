"""The conventions of ``kinova-ros`` (Kinova's ROS 1 driver, ``kinova_driver``), as its source
documents them, and their conversion to the project's SI units.

Facts of the interface (``kinova_driver/src/kinova_arm.cpp`` and the README of
``Kinovarobotics/kinova-ros``, noetic-devel):

- Every name is under ``/<robot_name>_driver/``; the robot name defaults to the robot type
  (``m1n6s200`` for the 2-finger Mico) and prefixes the joint names:
  ``<robot_name>_joint_1..6``, then ``_joint_finger_1..2``, then ``_joint_finger_tip_1..2``.
- ``out/joint_state`` (``sensor_msgs/JointState``), published every ``status_interval_seconds``
  (0.1 s by default: set 0.01 for a 100 Hz loop): ``position`` in rad (the API's degrees times
  pi/180, no offset), fingers at ``units * 80/6800`` deg; ``velocity`` in rad/s when
  ``convert_joint_velocities`` is true (the default), the API's deg/s otherwise; ``effort`` the
  joint torques, N m (gravity-compensated when
  ``torque_parameters/publish_torque_with_gravity_compensation`` is true).
- ``out/joint_torques`` (``kinova_msgs/JointAngles``, ``joint1..7``, N m): the same torques.
- ``out/tool_wrench`` (``geometry_msgs/WrenchStamped``): the driver's wrench, base frame.
- ``in/joint_velocity`` (``kinova_msgs/JointVelocity``, deg/s): to be published at 100 Hz,
  the period of the arm's DSP loop; commands beyond that queue in a 2000-deep buffer.
- ``fingers_action/finger_positions`` (``kinova_msgs/SetFingersPositionAction``): finger
  positions in actuator units, 0 open to 6800 closed (80 degrees).
- Services ``in/start``, ``in/stop`` (``kinova_msgs/Start``, ``Stop``), ``in/home_arm``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: Arm joints of the Mico (m1n6s200).
ARM_JOINTS = 6
#: Fingers of the 2-finger hand.
FINGERS = 2
#: The period of the arm's DSP loop, s: the one rate at which velocity commands are streamed.
COMMAND_PERIOD = 0.01
#: Depth of the driver's command buffer.
COMMAND_BUFFER = 2000
#: Finger position, in actuator units, of closure 1 (fully closed, 80 degrees).
FINGER_UNITS_CLOSED = 6800.0
#: The driver's ``finger_conv_ratio_`` (non-Jaco-v1 fingers): degrees per actuator unit.
FINGER_DEG_PER_UNIT = 80.0 / 6800.0
#: The proximal finger angle at closure 1, rad.
FINGER_ANGLE_CLOSED = math.radians(80.0)


@dataclass(frozen=True)
class DriverNames:
    """The driver's topic, action, service and joint names for one robot name."""

    robot_name: str = "m1n6s200"

    @property
    def driver(self) -> str:
        return f"/{self.robot_name}_driver"

    @property
    def joint_state(self) -> str:
        return f"{self.driver}/out/joint_state"

    @property
    def joint_torques(self) -> str:
        return f"{self.driver}/out/joint_torques"

    @property
    def tool_wrench(self) -> str:
        return f"{self.driver}/out/tool_wrench"

    @property
    def joint_velocity(self) -> str:
        return f"{self.driver}/in/joint_velocity"

    @property
    def fingers_action(self) -> str:
        return f"{self.driver}/fingers_action/finger_positions"

    def service(self, name: str) -> str:
        """``in/start``, ``in/stop``, ``in/home_arm``, ``in/set_zero_torques``."""
        return f"{self.driver}/in/{name}"

    def parameter(self, name: str) -> str:
        """A driver parameter, e.g. ``torque_parameters/publish_torque_with_gravity_compensation``."""
        return f"{self.driver}/{name}"

    @property
    def arm_joints(self) -> list[str]:
        return [f"{self.robot_name}_joint_{i}" for i in range(1, ARM_JOINTS + 1)]

    @property
    def finger_joints(self) -> list[str]:
        return [f"{self.robot_name}_joint_finger_{i}" for i in range(1, FINGERS + 1)]

    @property
    def finger_tip_joints(self) -> list[str]:
        return [f"{self.robot_name}_joint_finger_tip_{i}" for i in range(1, FINGERS + 1)]

    @property
    def joint_state_names(self) -> list[str]:
        """The order of ``out/joint_state``: arm, fingers, finger tips."""
        return self.arm_joints + self.finger_joints + self.finger_tip_joints


def deg(rad: float) -> float:
    """rad (or rad/s) to the driver's degrees (deg/s)."""
    return rad * (180.0 / math.pi)


def rad(degrees: float) -> float:
    """The driver's degrees (deg/s) to rad (rad/s)."""
    return degrees * (math.pi / 180.0)


def finger_units(closure: float) -> float:
    """A finger closure (0 open, 1 closed: the controller's and the simulation's) in actuator
    units, clamped to the driver's range."""
    return min(max(closure, 0.0), 1.0) * FINGER_UNITS_CLOSED


def closure_from_units(units: float) -> float:
    """Actuator units to a closure."""
    return units / FINGER_UNITS_CLOSED


def closure_from_angle(angle: float) -> float:
    """A finger joint's ``out/joint_state`` position (rad) to a closure."""
    return angle / FINGER_ANGLE_CLOSED


def angle_from_closure(closure: float) -> float:
    """A closure to the finger joint position ``out/joint_state`` publishes, rad."""
    return closure * FINGER_ANGLE_CLOSED
