<?xml version="1.0"?>
<!-- lfo9: the 9-DOF upper-body robot of the LfO Labanotation work (Ikeuchi et al., MSRA), as the MSRAbot
  of microsoft/gestureBotDesignKit (src/Libraries/MSRAbot) drives it: 9 Futaba RS303MR servos, ids as in its
  hardware.py. Written by the retarget project from that code; primitive shapes, no meshes.
  Every joint angle is the servo's own angle (0.1-degree units / 10, 0 at its centre), as that hardware.py
  finally sends it; the axes reproduce msrabot.py's shoulder/elbow kinematics, including its fixed
  ("static") elbow twist of 0.25 rad. Zero pose: head level, arms straight out sideways; rest: arms hanging.
  Offsets from the MSRAbot 3-D viewer (msrabot.js): shoulders 67 mm out and 53 mm up from the torso servo,
  neck 70 mm up, forearm 50 mm; upper arm (65 mm), head and body sizes are estimates.
  Frames: x forward, y left, z up. -->
<robot name="lfo9">
  <!-- pedestal -->
  <link name="base_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.3"/><inertia ixx="3e-05" ixy="0" ixz="0" iyy="3e-05" iyz="0" izz="3e-05"/></inertial>
    <visual><origin xyz="0 0 0.04" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.08"/></geometry></visual>
    <collision><origin xyz="0 0 0.04" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.08"/></geometry></collision>
  </link>
  <!-- servo 1 'torso': turns the body (hardware.py clamps it to -90..90 deg) -->
  <joint name="torso_yaw" type="revolute">
    <parent link="base_link"/><child link="torso_link"/>
    <origin xyz="0 0 0.085" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" velocity="6" effort="0.5"/>
  </joint>
  <!-- body -->
  <link name="torso_link">
    <inertial><origin xyz="0 0 0.035" rpy="0 0 0"/><mass value="0.15"/><inertia ixx="1.5e-05" ixy="0" ixz="0" iyy="1.5e-05" iyz="0" izz="1.5e-05"/></inertial>
    <visual><origin xyz="0 0 0.035" rpy="0 0 0"/><geometry><box size="0.07 0.1 0.07"/></geometry></visual>
    <collision><origin xyz="0 0 0.035" rpy="0 0 0"/><geometry><box size="0.07 0.1 0.07"/></geometry></collision>
  </link>
  <!-- between the shoulders -->
  <joint name="chest_joint" type="fixed">
    <parent link="torso_link"/><child link="chest"/>
    <origin xyz="0 0 0.053" rpy="0 0 0"/>
  </joint>
  <!-- chest frame aligned with the performer's body frame (x forward, y left, z up) -->
  <link name="chest">
  </link>
  <!-- servo 2 'neck': turns the head, + = to the robot's right (msrabot.py sends minus the azimuth; clamp -90..90 deg) -->
  <joint name="head_yaw" type="revolute">
    <parent link="torso_link"/><child link="neck_link"/>
    <origin xyz="0 0 0.07" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" velocity="6" effort="0.5"/>
  </joint>
  <!-- neck -->
  <link name="neck_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.03"/><inertia ixx="3e-06" ixy="0" ixz="0" iyy="3e-06" iyz="0" izz="3e-06"/></inertial>
    <visual><origin xyz="0 0 0.008" rpy="0 0 0"/><geometry><cylinder radius="0.014" length="0.012"/></geometry></visual>
    <collision><origin xyz="0 0 0.008" rpy="0 0 0"/><geometry><cylinder radius="0.014" length="0.012"/></geometry></collision>
  </link>
  <!-- servo 3 'head': nods the head, + = looking down (range assumed) -->
  <joint name="head_pitch" type="revolute">
    <parent link="neck_link"/><child link="head_link"/>
    <origin xyz="0 0 0.02" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.0471975511965976" upper="1.0471975511965976" velocity="6" effort="0.5"/>
  </joint>
  <!-- head -->
  <link name="head_link">
    <inertial><origin xyz="0 0 0.04" rpy="0 0 0"/><mass value="0.08"/><inertia ixx="8e-06" ixy="0" ixz="0" iyy="8e-06" iyz="0" izz="8e-06"/></inertial>
    <visual><origin xyz="0 0 0.04" rpy="0 0 0"/><geometry><box size="0.08 0.09 0.07"/></geometry></visual>
    <collision><origin xyz="0 0 0.04" rpy="0 0 0"/><geometry><box size="0.08 0.09 0.07"/></geometry></collision>
  </link>
  <joint name="head_top_joint" type="fixed">
    <parent link="head_link"/><child link="head_top"/>
    <origin xyz="0 0 0.07" rpy="0 0 0"/>
  </joint>
  <!-- top of the head: the head segment runs head_link -> head_top -->
  <link name="head_top">
  </link>
  <joint name="head_face_joint" type="fixed">
    <parent link="head_link"/><child link="head_face"/>
    <origin xyz="0.04 0 0.04" rpy="0 0 0"/>
  </joint>
  <!-- centre of the face: head_link -> head_face is the gaze direction -->
  <link name="head_face">
  </link>
  <!-- servo 7 'lshoulder': swings the arm forward/backward -->
  <joint name="l_shoulder_pitch" type="revolute">
    <parent link="torso_link"/><child link="l_shoulder_link"/>
    <origin xyz="0 0.067 0.053" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.6179938779914944" upper="2.6179938779914944" velocity="6" effort="0.5"/>
  </joint>
  <link name="l_shoulder_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.04"/><inertia ixx="4e-06" ixy="0" ixz="0" iyy="4e-06" iyz="0" izz="4e-06"/></inertial>
    <visual><origin xyz="0 0.008 0" rpy="0 0 0"/><geometry><box size="0.03 0.01 0.03"/></geometry></visual>
    <collision><origin xyz="0 0.008 0" rpy="0 0 0"/><geometry><box size="0.03 0.01 0.03"/></geometry></collision>
  </link>
  <!-- servo 8 'larm': raises the arm sideways; 0 = straight out, -90 = hanging (clamp -90..90 deg) -->
  <joint name="l_shoulder_roll" type="revolute">
    <parent link="l_shoulder_link"/><child link="l_upper_arm_link"/>
    <origin xyz="0 0.03 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" velocity="6" effort="0.5"/>
  </joint>
  <link name="l_upper_arm_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.05"/><inertia ixx="5e-06" ixy="0" ixz="0" iyy="5e-06" iyz="0" izz="5e-06"/></inertial>
    <visual><origin xyz="0 0.03 0" rpy="1.570796327 0 0"/><geometry><cylinder radius="0.014" length="0.04"/></geometry></visual>
    <collision><origin xyz="0 0.03 0" rpy="1.570796327 0 0"/><geometry><cylinder radius="0.014" length="0.04"/></geometry></collision>
  </link>
  <!-- servo 9 'lhand': bends the elbow; the lower arm is turned 0.25 rad about the upper arm (msrabot.py's static elbow) -->
  <joint name="l_elbow" type="revolute">
    <parent link="l_upper_arm_link"/><child link="l_forearm_link"/>
    <origin xyz="0 0.065 0" rpy="0 0.25 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" velocity="6" effort="0.5"/>
  </joint>
  <link name="l_forearm_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.04"/><inertia ixx="4e-06" ixy="0" ixz="0" iyy="4e-06" iyz="0" izz="4e-06"/></inertial>
    <visual><origin xyz="0 0.033 0" rpy="1.570796327 0 0"/><geometry><cylinder radius="0.012" length="0.034"/></geometry></visual>
    <collision><origin xyz="0 0.033 0" rpy="1.570796327 0 0"/><geometry><cylinder radius="0.012" length="0.034"/></geometry></collision>
  </link>
  <joint name="l_hand_tip_joint" type="fixed">
    <parent link="l_forearm_link"/><child link="l_hand_tip"/>
    <origin xyz="0 0.05 0" rpy="0 0 0"/>
  </joint>
  <!-- end of the hand (forearm 50 mm) -->
  <link name="l_hand_tip">
  </link>
  <!-- servo 4 'rshoulder': swings the arm forward/backward -->
  <joint name="r_shoulder_pitch" type="revolute">
    <parent link="torso_link"/><child link="r_shoulder_link"/>
    <origin xyz="0 -0.067 0.053" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.6179938779914944" upper="2.6179938779914944" velocity="6" effort="0.5"/>
  </joint>
  <link name="r_shoulder_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.04"/><inertia ixx="4e-06" ixy="0" ixz="0" iyy="4e-06" iyz="0" izz="4e-06"/></inertial>
    <visual><origin xyz="0 -0.008 0" rpy="0 0 0"/><geometry><box size="0.03 0.01 0.03"/></geometry></visual>
    <collision><origin xyz="0 -0.008 0" rpy="0 0 0"/><geometry><box size="0.03 0.01 0.03"/></geometry></collision>
  </link>
  <!-- servo 5 'rarm': raises the arm sideways; 0 = straight out, +90 = hanging (clamp -90..90 deg) -->
  <joint name="r_shoulder_roll" type="revolute">
    <parent link="r_shoulder_link"/><child link="r_upper_arm_link"/>
    <origin xyz="0 -0.03 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" velocity="6" effort="0.5"/>
  </joint>
  <link name="r_upper_arm_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.05"/><inertia ixx="5e-06" ixy="0" ixz="0" iyy="5e-06" iyz="0" izz="5e-06"/></inertial>
    <visual><origin xyz="0 -0.03 0" rpy="1.570796327 0 0"/><geometry><cylinder radius="0.014" length="0.04"/></geometry></visual>
    <collision><origin xyz="0 -0.03 0" rpy="1.570796327 0 0"/><geometry><cylinder radius="0.014" length="0.04"/></geometry></collision>
  </link>
  <!-- servo 6 'rhand': bends the elbow; the lower arm is turned 0.25 rad about the upper arm (msrabot.py's static elbow) -->
  <joint name="r_elbow" type="revolute">
    <parent link="r_upper_arm_link"/><child link="r_forearm_link"/>
    <origin xyz="0 -0.065 0" rpy="0 0.25 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" velocity="6" effort="0.5"/>
  </joint>
  <link name="r_forearm_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.04"/><inertia ixx="4e-06" ixy="0" ixz="0" iyy="4e-06" iyz="0" izz="4e-06"/></inertial>
    <visual><origin xyz="0 -0.033 0" rpy="1.570796327 0 0"/><geometry><cylinder radius="0.012" length="0.034"/></geometry></visual>
    <collision><origin xyz="0 -0.033 0" rpy="1.570796327 0 0"/><geometry><cylinder radius="0.012" length="0.034"/></geometry></collision>
  </link>
  <joint name="r_hand_tip_joint" type="fixed">
    <parent link="r_forearm_link"/><child link="r_hand_tip"/>
    <origin xyz="0 -0.05 0" rpy="0 0 0"/>
  </joint>
  <!-- end of the hand (forearm 50 mm) -->
  <link name="r_hand_tip">
  </link>
</robot>
