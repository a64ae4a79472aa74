<?xml version="1.0"?>
<!-- Generated from parabot.yaml by `python -m parabot_model.urdf`; do not edit by hand.
     The parallelogram loop is cut at joint7 (closure theta3 = pi/2 - theta2 + theta5,
     theta6 = theta2 - theta5): publish all of joint1..joint6. -->
<robot name="parabot">
  <link name="base_link">
    <visual>
      <origin xyz="0.0 0.0 -0.16" rpy="0.0 0.0 -1.5707963267948966"/>
      <geometry><cylinder radius="0.02" length="0.27999999999999997"/></geometry>
    </visual>
    <collision>
      <origin xyz="0.0 0.0 -0.16" rpy="0.0 0.0 -1.5707963267948966"/>
      <geometry><cylinder radius="0.02" length="0.27999999999999997"/></geometry>
    </collision>
  </link>
  <link name="link1">
    <visual name="motor_joint2">
      <origin xyz="0.0 0.07 0.0" rpy="-1.5707963267948966 0.0 0.0"/>
      <geometry><box size="0.052 0.052 0.1"/></geometry>
    </visual>
    <collision name="motor_joint2">
      <origin xyz="0.0 0.07 0.0" rpy="-1.5707963267948966 0.0 0.0"/>
      <geometry><box size="0.052 0.052 0.1"/></geometry>
    </collision>
    <visual name="motor_joint5">
      <origin xyz="0.0 -0.07 0.0" rpy="-1.5707963267948966 0.0 0.0"/>
      <geometry><box size="0.052 0.052 0.1"/></geometry>
    </visual>
    <collision name="motor_joint5">
      <origin xyz="0.0 -0.07 0.0" rpy="-1.5707963267948966 0.0 0.0"/>
      <geometry><box size="0.052 0.052 0.1"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="1.2"/>
      <inertia ixx="0.005880000000000001" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.005880000000000001"/>
    </inertial>
  </link>
  <link name="link2">
    <visual name="upper_arm_tube">
      <origin xyz="0.2 0.0 0.0" rpy="1.5707963267948966 0.0 1.5707963267948966"/>
      <geometry><box size="0.074 0.074 0.4"/></geometry>
    </visual>
    <collision name="upper_arm_tube">
      <origin xyz="0.2 0.0 0.0" rpy="1.5707963267948966 0.0 1.5707963267948966"/>
      <geometry><box size="0.074 0.074 0.4"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0.2 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="0.6220799999999983"/>
      <inertia ixx="0.001075783679999997" ixy="0.0" ixz="0.0" iyy="0.008832291839999975" iyz="0.0" izz="0.008832291839999975"/>
    </inertial>
  </link>
  <link name="link3">
    <visual name="forearm_tube">
      <origin xyz="0.0 0.1 0.0" rpy="-1.5707963267948966 -1.5707963267948966 0.0"/>
      <geometry><cylinder radius="0.032" length="0.6000000000000001"/></geometry>
    </visual>
    <collision name="forearm_tube">
      <origin xyz="0.0 0.1 0.0" rpy="-1.5707963267948966 -1.5707963267948966 0.0"/>
      <geometry><cylinder radius="0.032" length="0.6000000000000001"/></geometry>
    </collision>
    <visual name="wrist_motor">
      <origin xyz="0.0 0.4 0.0" rpy="-1.5707963267948966 0.0 0.0"/>
      <geometry><box size="0.052 0.052 0.1"/></geometry>
    </visual>
    <collision name="wrist_motor">
      <origin xyz="0.0 0.4 0.0" rpy="-1.5707963267948966 0.0 0.0"/>
      <geometry><box size="0.052 0.052 0.1"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0.0 0.246212709186069 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="1.2310831322531175"/>
      <inertia ixx="0.046917757300714874" ixy="0.0" ixz="0.0" iyy="0.000607101973227499" iyz="0.0" izz="0.046917757300714874"/>
    </inertial>
  </link>
  <link name="link4">
    <visual>
      <origin xyz="0.0 0.0 0.015" rpy="0.0 0.0 -1.5707963267948966"/>
      <geometry><cylinder radius="0.02" length="0.03"/></geometry>
    </visual>
    <collision>
      <origin xyz="0.0 0.0 0.015" rpy="0.0 0.0 -1.5707963267948966"/>
      <geometry><cylinder radius="0.02" length="0.03"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"/>
    </inertial>
  </link>
  <link name="link5">
    <visual name="crank_tube">
      <origin xyz="0.1 0.0 0.0" rpy="1.5707963267948966 0.0 1.5707963267948966"/>
      <geometry><box size="0.014 0.014 0.2"/></geometry>
    </visual>
    <collision name="crank_tube">
      <origin xyz="0.1 0.0 0.0" rpy="1.5707963267948966 0.0 1.5707963267948966"/>
      <geometry><box size="0.014 0.014 0.2"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0.1 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="0.05184000000000001"/>
      <inertia ixx="2.557440000000001e-06" ixy="0.0" ixz="0.0" iyy="0.0001740787200000001" iyz="0.0" izz="0.0001740787200000001"/>
    </inertial>
  </link>
  <link name="link6">
    <visual name="coupler_tube">
      <origin xyz="0.2 0.0 0.0" rpy="1.5707963267948966 0.0 1.5707963267948966"/>
      <geometry><box size="0.026 0.026 0.4"/></geometry>
    </visual>
    <collision name="coupler_tube">
      <origin xyz="0.2 0.0 0.0" rpy="1.5707963267948966 0.0 1.5707963267948966"/>
      <geometry><box size="0.026 0.026 0.4"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0.2 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="0.29807999999999996"/>
      <inertia ixx="5.345567999999999e-05" ixy="0.0" ixz="0.0" iyy="0.004001127840000002" iyz="0.0" izz="0.004001127840000002"/>
    </inertial>
  </link>
  <link name="tool0"/>
  <joint name="joint1" type="revolute">  <!-- motor: effort = the drive's peak torque -->
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" effort="9.0" velocity="3.0"/>
  </joint>
  <joint name="joint2" type="revolute">  <!-- motor: effort = the drive's peak torque -->
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.0 0.0 0.0" rpy="-1.5707963267948966 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-2.792526803190927" upper="-0.3490658503988659" effort="9.0" velocity="2.0"/>
  </joint>
  <joint name="joint3" type="revolute">  <!-- passive, from the loop closure -->
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.4 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-1.2217304763960306" upper="1.2217304763960306" effort="0.0" velocity="4.0"/>
  </joint>
  <joint name="joint4" type="revolute">  <!-- motor: effort = the drive's peak torque -->
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0.0 0.4 0.0" rpy="-1.5707963267948966 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-4.71238898038469" upper="4.71238898038469" effort="9.0" velocity="4.0"/>
  </joint>
  <joint name="joint5" type="revolute">  <!-- motor: effort = the drive's peak torque -->
    <parent link="link1"/>
    <child link="link5"/>
    <origin xyz="0.0 0.0 0.0" rpy="-1.5707963267948966 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-4.363323129985824" upper="-2.0943951023931957" effort="9.0" velocity="2.0"/>
  </joint>
  <joint name="joint6" type="revolute">  <!-- passive, from the loop closure -->
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0.2 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="0.3490658503988659" upper="2.792526803190927" effort="0.0" velocity="4.0"/>
  </joint>
  <joint name="tool0_joint" type="fixed">
    <parent link="link4"/>
    <child link="tool0"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
  </joint>
  <ros2_control name="parabot_system" type="system">
    <hardware>
      <plugin>mock_components/GenericSystem</plugin>
    </hardware>
    <joint name="joint1">
      <command_interface name="effort">
        <param name="min">-9.0</param>
        <param name="max">9.0</param>
      </command_interface>
      <state_interface name="position">
        <param name="initial_value">0.0</param>
      </state_interface>
      <state_interface name="velocity"/>
    </joint>
    <joint name="joint2">
      <command_interface name="effort">
        <param name="min">-9.0</param>
        <param name="max">9.0</param>
      </command_interface>
      <state_interface name="position">
        <param name="initial_value">-1.5707963267948966</param>
      </state_interface>
      <state_interface name="velocity"/>
    </joint>
    <joint name="joint5">
      <command_interface name="effort">
        <param name="min">-9.0</param>
        <param name="max">9.0</param>
      </command_interface>
      <state_interface name="position">
        <param name="initial_value">-3.141592653589793</param>
      </state_interface>
      <state_interface name="velocity"/>
    </joint>
    <joint name="joint4">
      <command_interface name="effort">
        <param name="min">-9.0</param>
        <param name="max">9.0</param>
      </command_interface>
      <state_interface name="position">
        <param name="initial_value">0.0</param>
      </state_interface>
      <state_interface name="velocity"/>
    </joint>
  </ros2_control>
</robot>
