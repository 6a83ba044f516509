<?xml version="1.0"?>
<!-- Generated from silpose_ros/data/avatar.yaml by silpose_ros (height 1.750 m). -->
<robot name="silpose_avatar">
  <material name="skin"><color rgba="0.85 0.65 0.5 1"/></material>
  <link name="world">
  </link>
  <link name="root_x_link">
  </link>
  <link name="root_y_link">
  </link>
  <link name="root_z_link">
  </link>
  <link name="pelvis">
    <visual><origin xyz="0 -0.085 -0.01"/><geometry><sphere radius="0.115"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="0 0.085 -0.01"/><geometry><sphere radius="0.115"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="0 0 -0.01" rpy="0 1.5708 1.5708"/><geometry><cylinder radius="0.115" length="0.17"/></geometry><material name="skin"/></visual>
  </link>
  <link name="spine_pitch_link">
  </link>
  <link name="spine_roll_link">
  </link>
  <link name="torso">
    <visual><origin xyz="0 0 0"/><geometry><sphere radius="0.125"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="0 0 0.2"/><geometry><sphere radius="0.13"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="0 0 0.1" rpy="0 0 0"/><geometry><cylinder radius="0.1275" length="0.2"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="0 -0.075 0.33"/><geometry><sphere radius="0.13"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="0 0.075 0.33"/><geometry><sphere radius="0.13"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="0 0 0.33" rpy="0 1.5708 1.5708"/><geometry><cylinder radius="0.13" length="0.15"/></geometry><material name="skin"/></visual>
  </link>
  <link name="head">
    <visual><origin xyz="0 0 0.04"/><geometry><sphere radius="0.055"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="0.015 0 0.16"/><geometry><sphere radius="0.1"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="0.0075 0 0.1" rpy="0 0.124355 0"/><geometry><cylinder radius="0.0775" length="0.120934"/></geometry><material name="skin"/></visual>
  </link>
  <link name="left_shoulder_pitch_link">
  </link>
  <link name="left_shoulder_roll_link">
  </link>
  <link name="left_upper_arm">
    <visual><origin xyz="0 0 0"/><geometry><sphere radius="0.05"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="0 0 -0.325"/><geometry><sphere radius="0.04"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="0 0 -0.1625" rpy="0 3.14159 0"/><geometry><cylinder radius="0.045" length="0.325"/></geometry><material name="skin"/></visual>
  </link>
  <link name="left_forearm">
    <visual><origin xyz="0 0 0"/><geometry><sphere radius="0.04"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="0 0 -0.255"/><geometry><sphere radius="0.03"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="0 0 -0.1275" rpy="0 3.14159 0"/><geometry><cylinder radius="0.035" length="0.255"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="0 0 -0.255"/><geometry><sphere radius="0.035"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="0 0 -0.39"/><geometry><sphere radius="0.03"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="0 0 -0.3225" rpy="0 3.14159 0"/><geometry><cylinder radius="0.0325" length="0.135"/></geometry><material name="skin"/></visual>
  </link>
  <link name="right_shoulder_pitch_link">
  </link>
  <link name="right_shoulder_roll_link">
  </link>
  <link name="right_upper_arm">
    <visual><origin xyz="0 0 0"/><geometry><sphere radius="0.05"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="0 0 -0.325"/><geometry><sphere radius="0.04"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="0 0 -0.1625" rpy="0 3.14159 0"/><geometry><cylinder radius="0.045" length="0.325"/></geometry><material name="skin"/></visual>
  </link>
  <link name="right_forearm">
    <visual><origin xyz="0 0 0"/><geometry><sphere radius="0.04"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="0 0 -0.255"/><geometry><sphere radius="0.03"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="0 0 -0.1275" rpy="0 3.14159 0"/><geometry><cylinder radius="0.035" length="0.255"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="0 0 -0.255"/><geometry><sphere radius="0.035"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="0 0 -0.39"/><geometry><sphere radius="0.03"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="0 0 -0.3225" rpy="0 3.14159 0"/><geometry><cylinder radius="0.0325" length="0.135"/></geometry><material name="skin"/></visual>
  </link>
  <link name="left_hip_pitch_link">
  </link>
  <link name="left_thigh">
    <visual><origin xyz="0 0 0"/><geometry><sphere radius="0.085"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="0 0 -0.43"/><geometry><sphere radius="0.055"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="0 0 -0.215" rpy="0 3.14159 0"/><geometry><cylinder radius="0.07" length="0.43"/></geometry><material name="skin"/></visual>
  </link>
  <link name="left_shin">
    <visual><origin xyz="0 0 0"/><geometry><sphere radius="0.052"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="0 0 -0.43"/><geometry><sphere radius="0.04"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="0 0 -0.215" rpy="0 3.14159 0"/><geometry><cylinder radius="0.046" length="0.43"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="-0.03 0 -0.465"/><geometry><sphere radius="0.035"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="0.16 0 -0.475"/><geometry><sphere radius="0.025"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="0.065 0 -0.47" rpy="0 1.62338 0"/><geometry><cylinder radius="0.03" length="0.190263"/></geometry><material name="skin"/></visual>
  </link>
  <link name="right_hip_pitch_link">
  </link>
  <link name="right_thigh">
    <visual><origin xyz="0 0 0"/><geometry><sphere radius="0.085"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="0 0 -0.43"/><geometry><sphere radius="0.055"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="0 0 -0.215" rpy="0 3.14159 0"/><geometry><cylinder radius="0.07" length="0.43"/></geometry><material name="skin"/></visual>
  </link>
  <link name="right_shin">
    <visual><origin xyz="0 0 0"/><geometry><sphere radius="0.052"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="0 0 -0.43"/><geometry><sphere radius="0.04"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="0 0 -0.215" rpy="0 3.14159 0"/><geometry><cylinder radius="0.046" length="0.43"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="-0.03 0 -0.465"/><geometry><sphere radius="0.035"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="0.16 0 -0.475"/><geometry><sphere radius="0.025"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="0.065 0 -0.47" rpy="0 1.62338 0"/><geometry><cylinder radius="0.03" length="0.190263"/></geometry><material name="skin"/></visual>
  </link>
  <joint name="root_x" type="prismatic">
    <parent link="world"/>
    <child link="root_x_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-4" upper="4" effort="100" velocity="10"/>
  </joint>
  <joint name="root_y" type="prismatic">
    <parent link="root_x_link"/>
    <child link="root_y_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="100" velocity="10"/>
  </joint>
  <joint name="root_z" type="prismatic">
    <parent link="root_y_link"/>
    <child link="root_z_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.5" upper="1.1" effort="100" velocity="10"/>
  </joint>
  <joint name="root_yaw" type="revolute">
    <parent link="root_z_link"/>
    <child link="pelvis"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159" upper="3.14159" effort="100" velocity="10"/>
  </joint>
  <joint name="spine_pitch" type="revolute">
    <parent link="pelvis"/>
    <child link="spine_pitch_link"/>
    <origin xyz="0 0 0.05" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.35" upper="1.2" effort="100" velocity="10"/>
  </joint>
  <joint name="spine_roll" type="revolute">
    <parent link="spine_pitch_link"/>
    <child link="spine_roll_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.5" upper="0.5" effort="100" velocity="10"/>
  </joint>
  <joint name="spine_yaw" type="revolute">
    <parent link="spine_roll_link"/>
    <child link="torso"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.7" upper="0.7" effort="100" velocity="10"/>
  </joint>
  <joint name="neck_pitch" type="revolute">
    <parent link="torso"/>
    <child link="head"/>
    <origin xyz="0 0 0.49" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.6" upper="0.8" effort="100" velocity="10"/>
  </joint>
  <joint name="left_shoulder_pitch" type="revolute">
    <parent link="torso"/>
    <child link="left_shoulder_pitch_link"/>
    <origin xyz="0 0.175 0.455" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1" upper="3" effort="100" velocity="10"/>
  </joint>
  <joint name="left_shoulder_roll" type="revolute">
    <parent link="left_shoulder_pitch_link"/>
    <child link="left_shoulder_roll_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.3" upper="2.8" effort="100" velocity="10"/>
  </joint>
  <joint name="left_shoulder_yaw" type="revolute">
    <parent link="left_shoulder_roll_link"/>
    <child link="left_upper_arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.3" upper="1.3" effort="100" velocity="10"/>
  </joint>
  <joint name="left_elbow" type="revolute">
    <parent link="left_upper_arm"/>
    <child link="left_forearm"/>
    <origin xyz="0 0 -0.325" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="2.5" effort="100" velocity="10"/>
  </joint>
  <joint name="right_shoulder_pitch" type="revolute">
    <parent link="torso"/>
    <child link="right_shoulder_pitch_link"/>
    <origin xyz="0 -0.175 0.455" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1" upper="3" effort="100" velocity="10"/>
  </joint>
  <joint name="right_shoulder_roll" type="revolute">
    <parent link="right_shoulder_pitch_link"/>
    <child link="right_shoulder_roll_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-0.3" upper="2.8" effort="100" velocity="10"/>
  </joint>
  <joint name="right_shoulder_yaw" type="revolute">
    <parent link="right_shoulder_roll_link"/>
    <child link="right_upper_arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-1.3" upper="1.3" effort="100" velocity="10"/>
  </joint>
  <joint name="right_elbow" type="revolute">
    <parent link="right_upper_arm"/>
    <child link="right_forearm"/>
    <origin xyz="0 0 -0.325" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="2.5" effort="100" velocity="10"/>
  </joint>
  <joint name="left_hip_pitch" type="revolute">
    <parent link="pelvis"/>
    <child link="left_hip_pitch_link"/>
    <origin xyz="0 0.09 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.5" upper="2" effort="100" velocity="10"/>
  </joint>
  <joint name="left_hip_roll" type="revolute">
    <parent link="left_hip_pitch_link"/>
    <child link="left_thigh"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.4" upper="0.9" effort="100" velocity="10"/>
  </joint>
  <joint name="left_knee" type="revolute">
    <parent link="left_thigh"/>
    <child link="left_shin"/>
    <origin xyz="0 0 -0.43" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="2.4" effort="100" velocity="10"/>
  </joint>
  <joint name="right_hip_pitch" type="revolute">
    <parent link="pelvis"/>
    <child link="right_hip_pitch_link"/>
    <origin xyz="0 -0.09 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.5" upper="2" effort="100" velocity="10"/>
  </joint>
  <joint name="right_hip_roll" type="revolute">
    <parent link="right_hip_pitch_link"/>
    <child link="right_thigh"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-0.4" upper="0.9" effort="100" velocity="10"/>
  </joint>
  <joint name="right_knee" type="revolute">
    <parent link="right_thigh"/>
    <child link="right_shin"/>
    <origin xyz="0 0 -0.43" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="2.4" effort="100" velocity="10"/>
  </joint>
</robot>
