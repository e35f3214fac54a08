<?xml version="1.0"?>
<!--
  Differential-drive robot with a turntable deck.

  Frames: base_link sits on the wheel axle, midway between the wheels, 0.05 m above the
  ground when the robot stands on flat ground; x forward, z up. Every collision shape is a
  primitive; every inertia is the closed form, about the link's centre of mass, of the link's
  body (its first visual) with its mass (solid cylinder: I_axis = m r^2 / 2, I_across =
  m (3 r^2 + h^2) / 12; solid sphere: 2 m r^2 / 5). Load with URDF_USE_INERTIA_FROM_FILE,
  or PyBullet recomputes inertia from the collision shapes.

  Dimensions (m): chassis cylinder r 0.15 x h 0.08, centred 0.02 above the axle (0.03 to 0.11
  above ground); wheels r 0.05 x w 0.02 at y = +-0.10 (track width 0.20); ball casters
  r 0.02 at x = +-0.11 touching the ground; deck disc r 0.12 x h 0.01 on a passive vertical
  turntable joint, its top 0.12 above ground (0.02 above the wheel tops, so a carried plate
  rests only on decks). Total mass 2.8 kg.

  Each wheel collides as a ball of the wheel's radius (drawn as a cylinder): a flat cylinder
  touches the ground along a line and Bullet picks its contact point at one rim or the other,
  which moves the effective track by up to half the tyre width; a ball's one contact point lies
  in the wheel's mid-plane, so (v, w) map to wheel speeds exactly. The balls reach 0.15 from the
  centre, no farther than the chassis.

  Contacts (PyBullet multiplies the coefficients of the two bodies in contact, and the ground
  plane is given 1.0): wheels grip (lateral 1.0) with no spinning friction, which would
  otherwise resist turning on the spot; casters are frictionless balls, standing in for ball
  transfer units, so they carry weight without dragging sideways; the chassis is frictionless
  so a pushed crate slides along the bumper instead of twisting the robot; the deck grips
  a carried plate (lateral 1.0).
-->
<robot name="diff_drive">

  <link name="base_link">
    <inertial>
      <!-- chassis 2.0 kg, centre of mass 0.02 above the axle; inertia about that centre -->
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.012317" ixy="0" ixz="0" iyy="0.012317" iyz="0" izz="0.0225"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <geometry><cylinder radius="0.15" length="0.08"/></geometry>
      <material name="chassis_grey"><color rgba="0.35 0.38 0.42 1"/></material>
    </visual>
    <visual>
      <!-- a nose marker so heading is visible from above -->
      <origin xyz="0.12 0 0.061" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.002"/></geometry>
      <material name="nose_orange"><color rgba="0.95 0.55 0.1 1"/></material>
    </visual>
    <collision>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <geometry><cylinder radius="0.15" length="0.08"/></geometry>
    </collision>
    <contact>
      <lateral_friction value="0.0"/>
      <rolling_friction value="0.0"/>
      <spinning_friction value="0.0"/>
    </contact>
  </link>

  <link name="left_wheel">
    <inertial>
      <!-- 0.2 kg; spin axis y: Iyy = m r^2 / 2, Ixx = Izz = m (3 r^2 + w^2) / 12 -->
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="0.00013167" ixy="0" ixz="0" iyy="0.00025" iyz="0" izz="0.00013167"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.05" length="0.02"/></geometry>
      <material name="tyre_black"><color rgba="0.08 0.08 0.08 1"/></material>
    </visual>
    <collision>
      <!-- a ball of the wheel's radius: its one contact point lies in the wheel's mid-plane -->
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
    </collision>
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.0"/>
      <spinning_friction value="0.0"/>
    </contact>
  </link>

  <link name="right_wheel">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="0.00013167" ixy="0" ixz="0" iyy="0.00025" iyz="0" izz="0.00013167"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.05" length="0.02"/></geometry>
      <material name="tyre_black"/>
    </visual>
    <collision>
      <!-- a ball of the wheel's radius: its one contact point lies in the wheel's mid-plane -->
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
    </collision>
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.0"/>
      <spinning_friction value="0.0"/>
    </contact>
  </link>

  <link name="front_caster">
    <inertial>
      <!-- 0.05 kg solid sphere: 2 m r^2 / 5 -->
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="0.000008" ixy="0" ixz="0" iyy="0.000008" iyz="0" izz="0.000008"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.02"/></geometry>
      <material name="caster_steel"><color rgba="0.75 0.75 0.78 1"/></material>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.02"/></geometry>
    </collision>
    <contact>
      <lateral_friction value="0.0"/>
      <rolling_friction value="0.0"/>
      <spinning_friction value="0.0"/>
    </contact>
  </link>

  <link name="rear_caster">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="0.000008" ixy="0" ixz="0" iyy="0.000008" iyz="0" izz="0.000008"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.02"/></geometry>
      <material name="caster_steel"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.02"/></geometry>
    </collision>
    <contact>
      <lateral_friction value="0.0"/>
      <rolling_friction value="0.0"/>
      <spinning_friction value="0.0"/>
    </contact>
  </link>

  <link name="deck">
    <inertial>
      <!-- 0.3 kg disc: Izz = m r^2 / 2, Ixx = Iyy = m (3 r^2 + h^2) / 12 -->
      <origin xyz="0 0 0.005" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.00108250" ixy="0" ixz="0" iyy="0.00108250" iyz="0" izz="0.00216"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.005" rpy="0 0 0"/>
      <geometry><cylinder radius="0.12" length="0.01"/></geometry>
      <material name="deck_blue"><color rgba="0.2 0.45 0.8 1"/></material>
    </visual>
    <collision>
      <origin xyz="0 0 0.005" rpy="0 0 0"/>
      <geometry><cylinder radius="0.12" length="0.01"/></geometry>
    </collision>
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.0"/>
      <spinning_friction value="0.0"/>
    </contact>
  </link>

  <joint name="left_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="left_wheel"/>
    <origin xyz="0 0.1 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="1.0" velocity="20.0"/>
  </joint>

  <joint name="right_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="right_wheel"/>
    <origin xyz="0 -0.1 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="1.0" velocity="20.0"/>
  </joint>

  <joint name="front_caster_joint" type="fixed">
    <parent link="base_link"/>
    <child link="front_caster"/>
    <origin xyz="0.11 0 -0.03" rpy="0 0 0"/>
  </joint>

  <joint name="rear_caster_joint" type="fixed">
    <parent link="base_link"/>
    <child link="rear_caster"/>
    <origin xyz="-0.11 0 -0.03" rpy="0 0 0"/>
  </joint>

  <!-- passive turntable: robots turn under a carried plate without twisting it -->
  <joint name="deck_joint" type="continuous">
    <parent link="base_link"/>
    <child link="deck"/>
    <origin xyz="0 0 0.06" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>

</robot>
