<?xml version="1.0"?>
<!--
  Kinova MICO v1 m1n6s200 (6 revolute joints with joint torque sensors, 2-finger gripper) for tactile-grasp.

  Kinematics, limits and inertials: Kinovarobotics/kinova-ros @ 924781d3 (noetic-devel), kinova_description,
  expanded with xacro; Copyright (c) 2017, Kinova Robotics inc., BSD 3-Clause (see NOTICE beside this file).
  Collision shapes: primitives (cylinder, capsule, box) that contain every vertex of Kinova's meshes,
  written by the tactile-grasp project; capsules use urdf-rs's <capsule radius length> (axis = local z).
  This is the simulation's variant: <capsule> is not URDF 1.0, so urdfdom and Pinocchio drop those four
  shapes and yourdfpy refuses the file. The standard file m1n6s200.urdf beside it is identical except
  that each capsule is a cylinder and two spheres (see README.md beside this file).

  Frames (documented in docs/FRAMES.md):
    root / m1n6s200_link_base  the base frame ("_base"): z up, the Kinova API base frame.
    m1n6s200_link_i            joint i's child link; every joint axis is the link's local z.
    m1n6s200_link_6            the hand body; the fingers point along its -z.
    m1n6s200_end_effector      the hand / tool frame ("_hand"): 0.16 m beyond joint 6 along the fingers,
                               z axis along the fingers toward the object (the paper's Fig. 1), the
                               Kinova API tool frame.
  Joint angle convention: URDF q_i [rad] = Kinova API actuator angle_i [deg] * pi/180.
  Finger joints: q_finger [rad] = API finger units (0..6800) * (80/6800) deg * pi/180; the tip joints are
  not actuated on the real robot (the sim couples them to the proximal joints).
-->
<robot name="m1n6s200">
  <link name="root"/>
  <link name="m1n6s200_link_base">
    <inertial>
      <origin xyz="0 0 0.1255" rpy="0 0 0"/>
      <mass value="0.46784"/>
      <inertia ixx="0.000951270861568" ixy="0" ixz="0" iyy="0.000951270861568" iyz="0" izz="0.00037427200000000004"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.07838" rpy="0 0 0"/>
      <geometry>
      <cylinder radius="0.04953" length="0.15675"/>
      </geometry>
    </collision>
  </link>
  <joint name="m1n6s200_joint_base" type="fixed">
    <parent link="root"/>
    <child link="m1n6s200_link_base"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="m1n6s200_link_1">
    <inertial>
      <origin xyz="0 -0.002 -0.0605" rpy="0 0 0"/>
      <mass value="0.7477"/>
      <inertia ixx="0.0015203172520400004" ixy="0" ixz="0" iyy="0.0015203172520400004" iyz="0" izz="0.00059816"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.07994" rpy="0 0 0"/>
      <geometry>
      <cylinder radius="0.0509" length="0.15988"/>
      </geometry>
    </collision>
  </link>
  <joint name="m1n6s200_joint_1" type="continuous">
    <parent link="m1n6s200_link_base"/>
    <child link="m1n6s200_link_1"/>
    <origin xyz="0 0 0.15675" rpy="0 3.141592653589793 0"/>
    <axis xyz="0 0 1.0"/>
    <limit effort="40.0" velocity="0.6283185307179586"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="m1n6s200_link_2">
    <inertial>
      <origin xyz="0 -0.145 -0.0076" rpy="0 0 0"/>
      <mass value="0.85968"/>
      <inertia ixx="0.004670909316288" ixy="0" ixz="0" iyy="0.00038685599999999993" iyz="0" izz="0.004670909316288"/>
    </inertial>
    <collision>
      <origin xyz="0 -0.145 -0.02192" rpy="1.5707963267948966 0 0"/>
      <geometry>
      <capsule radius="0.04671" length="0.29"/>
      </geometry>
    </collision>
  </link>
  <joint name="m1n6s200_joint_2" type="revolute">
    <parent link="m1n6s200_link_1"/>
    <child link="m1n6s200_link_2"/>
    <origin xyz="0 0.0016 -0.11875" rpy="-1.5707963267948966 0 3.141592653589793"/>
    <axis xyz="0 0 1.0"/>
    <limit lower="0.8726646259971648" upper="5.410520681182422" effort="80.0" velocity="0.6283185307179586"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="m1n6s200_link_3">
    <inertial>
      <origin xyz="0 0.0463 -0.0065" rpy="0 0 0"/>
      <mass value="0.606"/>
      <inertia ixx="0.0003837984648" ixy="0" ixz="0" iyy="0.0001212" iyz="0" izz="0.0003837984648"/>
    </inertial>
    <collision>
      <origin xyz="0 0.04671 -0.01004" rpy="1.5707963267948966 0 0"/>
      <geometry>
      <capsule radius="0.04516" length="0.091"/>
      </geometry>
    </collision>
  </link>
  <joint name="m1n6s200_joint_3" type="revolute">
    <parent link="m1n6s200_link_2"/>
    <child link="m1n6s200_link_3"/>
    <origin xyz="0 -0.29 0" rpy="0 3.141592653589793 0"/>
    <axis xyz="0 0 1.0"/>
    <limit lower="0.6108652381980153" upper="5.672320068981571" effort="40.0" velocity="0.6283185307179586"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="m1n6s200_link_4">
    <inertial>
      <origin xyz="0 -0.037 -0.0642" rpy="0 0 0"/>
      <mass value="0.426367"/>
      <inertia ixx="7.734969059999999e-05" ixy="0" ixz="0" iyy="7.734969059999999e-05" iyz="0" izz="0.0001428"/>
    </inertial>
    <collision>
      <origin xyz="0 -0.018505 -0.03205" rpy="2.6179938779914944 0 0"/>
      <geometry>
      <capsule radius="0.03879" length="0.0521"/>
      </geometry>
    </collision>
  </link>
  <joint name="m1n6s200_joint_4" type="continuous">
    <parent link="m1n6s200_link_3"/>
    <child link="m1n6s200_link_4"/>
    <origin xyz="0 0.1231 -0.0086" rpy="-1.5707963267948966 0 3.141592653589793"/>
    <axis xyz="0 0 1.0"/>
    <limit effort="20.0" velocity="0.8377580409572781"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="m1n6s200_link_5">
    <inertial>
      <origin xyz="0 -0.037 -0.0642" rpy="0 0 0"/>
      <mass value="0.426367"/>
      <inertia ixx="7.734969059999999e-05" ixy="0" ixz="0" iyy="7.734969059999999e-05" iyz="0" izz="0.0001428"/>
    </inertial>
    <collision>
      <origin xyz="0 -0.018505 -0.03205" rpy="2.6179938779914944 0 0"/>
      <geometry>
      <capsule radius="0.03879" length="0.0521"/>
      </geometry>
    </collision>
  </link>
  <joint name="m1n6s200_joint_5" type="continuous">
    <parent link="m1n6s200_link_4"/>
    <child link="m1n6s200_link_5"/>
    <origin xyz="0 -0.03703 -0.06414" rpy="1.0471975511965976 0 3.141592653589793"/>
    <axis xyz="0 0 1.0"/>
    <limit effort="20.0" velocity="0.8377580409572781"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="m1n6s200_link_6">
    <inertial>
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <mass value="0.78"/>
      <inertia ixx="0.00037049851799999997" ixy="0" ixz="0" iyy="0.00037049851799999997" iyz="0" izz="0.0006240000000000001"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.0602" rpy="0 0 0"/>
      <geometry>
      <box size="0.063 0.10853 0.1204"/>
      </geometry>
    </collision>
  </link>
  <joint name="m1n6s200_joint_6" type="continuous">
    <parent link="m1n6s200_link_5"/>
    <child link="m1n6s200_link_6"/>
    <origin xyz="0 -0.03703 -0.06414" rpy="1.0471975511965976 0 3.141592653589793"/>
    <axis xyz="0 0 1.0"/>
    <limit effort="20.0" velocity="0.8377580409572781"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="m1n6s200_end_effector"/>
  <joint name="m1n6s200_joint_end_effector" type="fixed">
    <parent link="m1n6s200_link_6"/>
    <child link="m1n6s200_end_effector"/>
    <origin xyz="0 0 -0.16" rpy="3.141592653589793 0 1.5707963267948966"/>
  </joint>
  <link name="m1n6s200_link_finger_1">
    <inertial>
      <origin xyz="0.022 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="7.8999684e-07" ixy="0" ixz="0" iyy="7.8999684e-07" iyz="0" izz="8e-08"/>
    </inertial>
    <collision>
      <origin xyz="0.02163 -0.00802 0" rpy="0 0 0"/>
      <geometry>
      <box size="0.05795 0.02649 0.02294"/>
      </geometry>
    </collision>
  </link>
  <joint name="m1n6s200_joint_finger_1" type="revolute">
    <parent link="m1n6s200_link_6"/>
    <child link="m1n6s200_link_finger_1"/>
    <origin xyz="-0.0025 0.03095 -0.11482" rpy="-1.570796327 0.649262481663582 1.5707963267949"/>
    <axis xyz="0 0 1.0"/>
    <limit lower="0.0" upper="1.51" effort="2.0" velocity="1.0"/>
  </joint>
  <link name="m1n6s200_link_finger_tip_1">
    <inertial>
      <origin xyz="0.022 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="7.8999684e-07" ixy="0" ixz="0" iyy="7.8999684e-07" iyz="0" izz="8e-08"/>
    </inertial>
    <collision>
      <origin xyz="0.01708 -0.00454 0" rpy="0 0 0"/>
      <geometry>
      <box size="0.05316 0.02008 0.0225"/>
      </geometry>
    </collision>
  </link>
  <joint name="m1n6s200_joint_finger_tip_1" type="revolute">
    <parent link="m1n6s200_link_finger_1"/>
    <child link="m1n6s200_link_finger_tip_1"/>
    <origin xyz="0.044 -0.003 0" rpy="0 0 0"/>
    <axis xyz="0 0 1.0"/>
    <limit lower="0.0" upper="2.0" effort="2.0" velocity="1.0"/>
  </joint>
  <link name="m1n6s200_link_finger_2">
    <inertial>
      <origin xyz="0.022 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="7.8999684e-07" ixy="0" ixz="0" iyy="7.8999684e-07" iyz="0" izz="8e-08"/>
    </inertial>
    <collision>
      <origin xyz="0.02163 -0.00802 0" rpy="0 0 0"/>
      <geometry>
      <box size="0.05795 0.02649 0.02294"/>
      </geometry>
    </collision>
  </link>
  <joint name="m1n6s200_joint_finger_2" type="revolute">
    <parent link="m1n6s200_link_6"/>
    <child link="m1n6s200_link_finger_2"/>
    <origin xyz="-0.0025 -0.03095 -0.11482" rpy="-1.570796327 0.649262481663582 -1.5707963267949"/>
    <axis xyz="0 0 1.0"/>
    <limit lower="0.0" upper="1.51" effort="2.0" velocity="1.0"/>
  </joint>
  <link name="m1n6s200_link_finger_tip_2">
    <inertial>
      <origin xyz="0.022 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="7.8999684e-07" ixy="0" ixz="0" iyy="7.8999684e-07" iyz="0" izz="8e-08"/>
    </inertial>
    <collision>
      <origin xyz="0.01708 -0.00454 0" rpy="0 0 0"/>
      <geometry>
      <box size="0.05316 0.02008 0.0225"/>
      </geometry>
    </collision>
  </link>
  <joint name="m1n6s200_joint_finger_tip_2" type="revolute">
    <parent link="m1n6s200_link_finger_2"/>
    <child link="m1n6s200_link_finger_tip_2"/>
    <origin xyz="0.044 -0.003 0" rpy="0 0 0"/>
    <axis xyz="0 0 1.0"/>
    <limit lower="0.0" upper="2.0" effort="2.0" velocity="1.0"/>
  </joint>
</robot>
