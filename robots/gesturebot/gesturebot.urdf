<?xml version="1.0"?>
<!-- gestureBot (microsoft/gestureBotDesignKit): 12 ROBOTIS XL-320 servos, ids as in its hardware.py.
  Written by the retarget project from that kit's code; primitive shapes, no meshes.
  Every joint angle is the servo's own angle from its centre (tick 512), in the direction the kit's
  gestureBot.py commands it: the axes below reproduce that code's shoulder/elbow kinematics exactly
  (calculateServoTargets), so the angles it sends point this model's segments the way it intends.
  Zero pose: head level, arms straight out sideways (the kit's servo zero); its rest has the arms hanging.
  Lengths: neck 48 mm, upper arm 72 mm, forearm 50 mm, shoulder offset 33 mm (the kit's 3-D viewer,
  gestureBot.js); heights and widths are estimates from XL-320 size (24 x 36 x 27 mm) and the build guide.
  Frames: x forward, y left, z up. -->
<robot name="gesturebot">
  <!-- desk base (base frame) -->
  <link name="base_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.15"/><inertia ixx="1.5e-05" ixy="0" ixz="0" iyy="1.5e-05" iyz="0" izz="1.5e-05"/></inertial>
    <visual><origin xyz="0 0 0.02" rpy="0 0 0"/><geometry><cylinder radius="0.05" length="0.04"/></geometry></visual>
    <collision><origin xyz="0 0 0.02" rpy="0 0 0"/><geometry><cylinder radius="0.05" length="0.04"/></geometry></collision>
  </link>
  <!-- servo 4 'hip': leans the whole body forward/backward (kit limits -20..14 deg) -->
  <joint name="hip_pitch" type="revolute">
    <parent link="base_link"/><child link="hip_link"/>
    <origin xyz="0 0 0.068" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.3490658503988659" upper="0.24434609527920614" velocity="6" effort="0.39"/>
  </joint>
  <!-- hip swing bracket under the spherical hip cover -->
  <link name="hip_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.03"/><inertia ixx="3e-06" ixy="0" ixz="0" iyy="3e-06" iyz="0" izz="3e-06"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.025"/></geometry></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.025"/></geometry></collision>
  </link>
  <!-- servo 3 'torso': turns the upper torso horizontally (kit limits -90..90 deg) -->
  <joint name="torso_yaw" type="revolute">
    <parent link="hip_link"/><child link="torso_link"/>
    <origin xyz="0 0 0.03" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" velocity="6" effort="0.39"/>
  </joint>
  <!-- upper torso frame: carries servo 2 (neck) and servos 5 and 9 (shoulders) -->
  <link name="torso_link">
    <inertial><origin xyz="0 0 0.04" rpy="0 0 0"/><mass value="0.06"/><inertia ixx="6e-06" ixy="0" ixz="0" iyy="6e-06" iyz="0" izz="6e-06"/></inertial>
    <visual><origin xyz="0 0 0.04" rpy="0 0 0"/><geometry><box size="0.045 0.06 0.07"/></geometry></visual>
    <collision><origin xyz="0 0 0.04" rpy="0 0 0"/><geometry><box size="0.045 0.06 0.07"/></geometry></collision>
  </link>
  <!-- between the shoulders -->
  <joint name="chest_joint" type="fixed">
    <parent link="torso_link"/><child link="chest"/>
    <origin xyz="0 0 0.065" rpy="0 0 0"/>
  </joint>
  <!-- chest frame aligned with the performer's body frame (x forward, y left, z up) -->
  <link name="chest">
  </link>
  <!-- servo 2 'neck': turns the head horizontally, + = to the robot's left (kit limits -90..90 deg) -->
  <joint name="head_yaw" type="revolute">
    <parent link="torso_link"/><child link="neck_link"/>
    <origin xyz="0 0 0.085" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" velocity="6" effort="0.39"/>
  </joint>
  <!-- neck -->
  <link name="neck_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.02"/><inertia ixx="2e-06" ixy="0" ixz="0" iyy="2e-06" iyz="0" izz="2e-06"/></inertial>
    <visual><origin xyz="0 0 0.008" rpy="0 0 0"/><geometry><cylinder radius="0.012" length="0.012"/></geometry></visual>
    <collision><origin xyz="0 0 0.008" rpy="0 0 0"/><geometry><cylinder radius="0.012" length="0.012"/></geometry></collision>
  </link>
  <!-- servo 1 'head': nods the head, + = looking down (kit limits -50..60 deg) -->
  <joint name="head_pitch" type="revolute">
    <parent link="neck_link"/><child link="head_link"/>
    <origin xyz="0 0 0.02" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.87266462599716477" upper="1.0471975511965976" velocity="6" effort="0.39"/>
  </joint>
  <!-- head (hood, face) -->
  <link name="head_link">
    <inertial><origin xyz="0 0 0.03" rpy="0 0 0"/><mass value="0.05"/><inertia ixx="5e-06" ixy="0" ixz="0" iyy="5e-06" iyz="0" izz="5e-06"/></inertial>
    <visual><origin xyz="0 0 0.03" rpy="0 0 0"/><geometry><box size="0.065 0.08 0.055"/></geometry></visual>
    <collision><origin xyz="0 0 0.03" rpy="0 0 0"/><geometry><box size="0.065 0.08 0.055"/></geometry></collision>
  </link>
  <joint name="head_top_joint" type="fixed">
    <parent link="head_link"/><child link="head_top"/>
    <origin xyz="0 0 0.048" rpy="0 0 0"/>
  </joint>
  <!-- top of the head: the head segment runs head_link -> head_top (48 mm) -->
  <link name="head_top">
  </link>
  <joint name="head_face_joint" type="fixed">
    <parent link="head_link"/><child link="head_face"/>
    <origin xyz="0.035 0 0.03" rpy="0 0 0"/>
  </joint>
  <!-- centre of the face: head_link -> head_face is the gaze direction -->
  <link name="head_face">
  </link>
  <!-- servo 9 'lshoulder': swings the arm forward/backward -->
  <joint name="l_shoulder_pitch" type="revolute">
    <parent link="torso_link"/><child link="l_shoulder_link"/>
    <origin xyz="0 0.035 0.065" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.6179938779914944" upper="2.6179938779914944" velocity="6" effort="0.39"/>
  </joint>
  <link name="l_shoulder_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.02"/><inertia ixx="2e-06" ixy="0" ixz="0" iyy="2e-06" iyz="0" izz="2e-06"/></inertial>
    <visual><origin xyz="0 0.011 0" rpy="0 0 0"/><geometry><box size="0.024 0.016 0.024"/></geometry></visual>
    <collision><origin xyz="0 0.011 0" rpy="0 0 0"/><geometry><box size="0.024 0.016 0.024"/></geometry></collision>
  </link>
  <!-- servo 10 'larm': raises the arm sideways; 0 = straight out, -90 = hanging (kit limits -90..90 deg) -->
  <joint name="l_shoulder_roll" type="revolute">
    <parent link="l_shoulder_link"/><child link="l_upper_arm_link"/>
    <origin xyz="0 0.033 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" velocity="6" effort="0.39"/>
  </joint>
  <link name="l_upper_arm_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.02"/><inertia ixx="2e-06" ixy="0" ixz="0" iyy="2e-06" iyz="0" izz="2e-06"/></inertial>
    <visual><origin xyz="0 0.017 0" rpy="1.570796327 0 0"/><geometry><cylinder radius="0.012" length="0.018"/></geometry></visual>
    <collision><origin xyz="0 0.017 0" rpy="1.570796327 0 0"/><geometry><cylinder radius="0.012" length="0.018"/></geometry></collision>
  </link>
  <!-- servo 11 'lelbow': turns the lower arm about the upper arm's long axis -->
  <joint name="l_upper_arm_twist" type="revolute">
    <parent link="l_upper_arm_link"/><child link="l_elbow_link"/>
    <origin xyz="0 0.03 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.6179938779914944" upper="2.6179938779914944" velocity="6" effort="0.39"/>
  </joint>
  <link name="l_elbow_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.02"/><inertia ixx="2e-06" ixy="0" ixz="0" iyy="2e-06" iyz="0" izz="2e-06"/></inertial>
    <visual><origin xyz="0 0.02 0" rpy="1.570796327 0 0"/><geometry><cylinder radius="0.012" length="0.032"/></geometry></visual>
    <collision><origin xyz="0 0.02 0" rpy="1.570796327 0 0"/><geometry><cylinder radius="0.012" length="0.032"/></geometry></collision>
  </link>
  <!-- servo 12 'lhand': bends the elbow (kit limits -90..90 deg) -->
  <joint name="l_elbow" type="revolute">
    <parent link="l_elbow_link"/><child link="l_forearm_link"/>
    <origin xyz="0 0.042 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" velocity="6" effort="0.39"/>
  </joint>
  <link name="l_forearm_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.02"/><inertia ixx="2e-06" ixy="0" ixz="0" iyy="2e-06" iyz="0" izz="2e-06"/></inertial>
    <visual><origin xyz="0 0.032 0" rpy="1.570796327 0 0"/><geometry><cylinder radius="0.01" length="0.036"/></geometry></visual>
    <collision><origin xyz="0 0.032 0" rpy="1.570796327 0 0"/><geometry><cylinder radius="0.01" length="0.036"/></geometry></collision>
  </link>
  <joint name="l_hand_tip_joint" type="fixed">
    <parent link="l_forearm_link"/><child link="l_hand_tip"/>
    <origin xyz="0 0.05 0" rpy="0 0 0"/>
  </joint>
  <!-- end of the hand (forearm 50 mm) -->
  <link name="l_hand_tip">
  </link>
  <!-- servo 5 'rshoulder': swings the arm forward/backward -->
  <joint name="r_shoulder_pitch" type="revolute">
    <parent link="torso_link"/><child link="r_shoulder_link"/>
    <origin xyz="0 -0.035 0.065" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.6179938779914944" upper="2.6179938779914944" velocity="6" effort="0.39"/>
  </joint>
  <link name="r_shoulder_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.02"/><inertia ixx="2e-06" ixy="0" ixz="0" iyy="2e-06" iyz="0" izz="2e-06"/></inertial>
    <visual><origin xyz="0 -0.011 0" rpy="0 0 0"/><geometry><box size="0.024 0.016 0.024"/></geometry></visual>
    <collision><origin xyz="0 -0.011 0" rpy="0 0 0"/><geometry><box size="0.024 0.016 0.024"/></geometry></collision>
  </link>
  <!-- servo 6 'rarm': raises the arm sideways; 0 = straight out, +90 = hanging (kit limits -90..90 deg) -->
  <joint name="r_shoulder_roll" type="revolute">
    <parent link="r_shoulder_link"/><child link="r_upper_arm_link"/>
    <origin xyz="0 -0.033 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" velocity="6" effort="0.39"/>
  </joint>
  <link name="r_upper_arm_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.02"/><inertia ixx="2e-06" ixy="0" ixz="0" iyy="2e-06" iyz="0" izz="2e-06"/></inertial>
    <visual><origin xyz="0 -0.017 0" rpy="1.570796327 0 0"/><geometry><cylinder radius="0.012" length="0.018"/></geometry></visual>
    <collision><origin xyz="0 -0.017 0" rpy="1.570796327 0 0"/><geometry><cylinder radius="0.012" length="0.018"/></geometry></collision>
  </link>
  <!-- servo 7 'relbow': turns the lower arm about the upper arm's long axis -->
  <joint name="r_upper_arm_twist" type="revolute">
    <parent link="r_upper_arm_link"/><child link="r_elbow_link"/>
    <origin xyz="0 -0.03 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.6179938779914944" upper="2.6179938779914944" velocity="6" effort="0.39"/>
  </joint>
  <link name="r_elbow_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.02"/><inertia ixx="2e-06" ixy="0" ixz="0" iyy="2e-06" iyz="0" izz="2e-06"/></inertial>
    <visual><origin xyz="0 -0.02 0" rpy="1.570796327 0 0"/><geometry><cylinder radius="0.012" length="0.032"/></geometry></visual>
    <collision><origin xyz="0 -0.02 0" rpy="1.570796327 0 0"/><geometry><cylinder radius="0.012" length="0.032"/></geometry></collision>
  </link>
  <!-- servo 8 'rhand': bends the elbow (kit limits -90..90 deg) -->
  <joint name="r_elbow" type="revolute">
    <parent link="r_elbow_link"/><child link="r_forearm_link"/>
    <origin xyz="0 -0.042 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" velocity="6" effort="0.39"/>
  </joint>
  <link name="r_forearm_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.02"/><inertia ixx="2e-06" ixy="0" ixz="0" iyy="2e-06" iyz="0" izz="2e-06"/></inertial>
    <visual><origin xyz="0 -0.032 0" rpy="1.570796327 0 0"/><geometry><cylinder radius="0.01" length="0.036"/></geometry></visual>
    <collision><origin xyz="0 -0.032 0" rpy="1.570796327 0 0"/><geometry><cylinder radius="0.01" length="0.036"/></geometry></collision>
  </link>
  <joint name="r_hand_tip_joint" type="fixed">
    <parent link="r_forearm_link"/><child link="r_hand_tip"/>
    <origin xyz="0 -0.05 0" rpy="0 0 0"/>
  </joint>
  <!-- end of the hand (forearm 50 mm) -->
  <link name="r_hand_tip">
  </link>
</robot>
