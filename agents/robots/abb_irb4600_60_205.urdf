<?xml version="1.0" encoding="UTF-8"?>
<!--
  ABB IRB 4600-60/2.05: armada robot description.
  Written by hand for armada from published parameters (no meshes, no vendor files copied).

  GEOMETRY (metres)
    OPW parameters of this arm (Brandstoetter, Angerer, Hofbaur, "An analytical solution of the
    inverse kinematics problem of industrial serial manipulators with an ortho-parallel basis
    and a spherical wrist", Austrian Robotics Workshop 2014), as published for the
    IRB 4600-60/2.05 in the opw_kinematics / rs-opw-kinematics parameter sets and in armada's
    design brief section 3:
      a1 = 0.175   a2 = -0.175   b = 0   c1 = 0.495   c2 = 0.900   c3 = 0.960   c4 = 0.135
    Cross-check: the reach to the wrist centre, a1 + c2 + hypot(c3, a2) = 2.051 m, matches the
    2.05 m of the model name; the flange centre at the all-zero pose is at
    x = a1 + c3 + c4 = 1.270, z = c1 + c2 - a2 = 1.570.

  CONVENTIONS (URDF joint values = ABB controller axis angles, RobotWare jointtarget, in rad)
    Zero pose = ABB calibration position: upper arm vertical, forearm horizontal pointing +x,
    wrist straight. Joint axes in the base frame at zero: joint_1 +z, joint_2 +y, joint_3 +y,
    joint_4 +x, joint_5 +y, joint_6 +x (ABB positive directions: axis 2 tilts the upper arm
    forward, axis 3 tilts the forearm down).
    Every link frame is parallel to base_link at the zero pose.
    OPW mapping: theta_i = sign_i * q_i - offset_i with
      offsets = (0, 0, -pi/2, 0, 0, 0), signs = (1, 1, 1, 1, 1, 1)
    i.e. theta_3 = q_3 + pi/2 (OPW's zero is the "candle" pose with the forearm vertical).
    joint_1 sits at the base origin; joint_2 at (a1, b, c1); joint_3 at c2 above joint_2;
    joint_4 at -a2 above joint_3 (the forearm axis); joint_5 at c3 along the forearm;
    joint_6 at c4 beyond joint_5, at the flange face.
    flange: REP-199 / ROS-Industrial flange frame, x out of the flange, = link_6 frame.
    tool0: z out of the flange, x pointing down (-z of base) at the zero pose: ABB's tool0
      frame, and exactly OPW's end-effector frame. tool0 = flange rotated +pi/2 about y.

  LIMITS
    Axis working range and maximum axis speed: ABB Product specification IRB 4600
    (3HAC032885-001, "Robot motion": working range and axis max. speed tables) and the
    IRB 4600 data sheet, IRB 4600-60/2.05, default ranges:
      axis 1  +180 / -180 deg   175 deg/s
      axis 2  +150 /  -90 deg   175 deg/s
      axis 3   +75 / -180 deg   175 deg/s
      axis 4  +400 / -400 deg   250 deg/s   (range beyond 2 pi is intended)
      axis 5  +120 / -125 deg   250 deg/s
      axis 6  +400 / -400 deg   360 deg/s   (range beyond 2 pi is intended)
    Read from secondary copies of those tables (ROS-Industrial abb_irb4600_support, which cites
    3HAC032885-001 Rev Z, and other tabulations, which agree with each other); check them
    against the product specification revision of your robot.
    effort: ABB publishes no per-axis torque rating. Every joint carries the same nominal figure,
      the static moment of the rated payload at full reach: 60 kg * 9.81 m/s^2 * 2.05 m
      = 1206.6 N m. armada does not use effort; do not use it for dynamics.
  Visuals are plain cylinders for orientation only (not the real shape).
  COLLISION (envelopes for armada's clearance checks; estimates, not read from ABB's dimension
    drawing: check them against 3HAC032885-001's drawings before relying on them)
    base: a drum r 0.43 m, 0.25 m high, holding the 0.512 x 0.676 m foot in either orientation
      (half diagonal 0.424 m); turret (link_1): r 0.28 m from z 0.25 to 0.61 m, about the axis 2
      housing at x 0.175 m; lower arm (link_2): a capsule r 0.15 m along the 0.90 m between axes 2
      and 3; elbow and axis-3/4 motor housing (link_3): a capsule r 0.16 m across the forearm's
      root, 0.175 m above axis 3; forearm (link_4): a capsule r 0.11 m over 0.70 m of the 0.96 m
      to the wrist (its ends' caps reach the elbow and the wrist); wrist (link_5): a sphere
      r 0.12 m about axis 5; flange (link_6): a disc r 0.07 m.
-->
<robot name="abb_irb4600_60_205">
  <material name="abb_graphite_white">
    <color rgba="0.92 0.92 0.90 1.0"/>
  </material>
  <material name="abb_dark_grey">
    <color rgba="0.25 0.25 0.25 1.0"/>
  </material>

  <!-- links -->
  <link name="base_link">
    <visual>
      <origin xyz="0 0 0.125" rpy="0 0 0"/>
      <geometry><cylinder radius="0.28" length="0.25"/></geometry>
      <material name="abb_graphite_white"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.125" rpy="0 0 0"/>
      <geometry><cylinder radius="0.43" length="0.25"/></geometry>
    </collision>
  </link>
  <link name="link_1">
    <visual>
      <origin xyz="0.0875 0 0.3725" rpy="0 0 0"/>
      <geometry><cylinder radius="0.2" length="0.245"/></geometry>
      <material name="abb_graphite_white"/>
    </visual>
    <collision>
      <origin xyz="0.07 0 0.43" rpy="0 0 0"/>
      <geometry><cylinder radius="0.28" length="0.36"/></geometry>
    </collision>
  </link>
  <link name="link_2">
    <visual>
      <origin xyz="0 0 0.45" rpy="0 0 0"/>
      <geometry><cylinder radius="0.11" length="0.9"/></geometry>
      <material name="abb_graphite_white"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.45" rpy="0 0 0"/>
      <geometry><capsule radius="0.15" length="0.90"/></geometry>
    </collision>
  </link>
  <link name="link_3">
    <visual>
      <origin xyz="0 0 0.0875" rpy="0 0 0"/>
      <geometry><cylinder radius="0.12" length="0.175"/></geometry>
      <material name="abb_graphite_white"/>
    </visual>
    <collision>
      <origin xyz="-0.03 0 0.15" rpy="0 1.5707963267948966 0"/>
      <geometry><capsule radius="0.16" length="0.36"/></geometry>
    </collision>
  </link>
  <link name="link_4">
    <visual>
      <origin xyz="0.48 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.08" length="0.96"/></geometry>
      <material name="abb_graphite_white"/>
    </visual>
    <collision>
      <origin xyz="0.48 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><capsule radius="0.11" length="0.70"/></geometry>
    </collision>
  </link>
  <link name="link_5">
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.07" length="0.14"/></geometry>
      <material name="abb_graphite_white"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.12"/></geometry>
    </collision>
  </link>
  <link name="link_6">
    <visual>
      <origin xyz="-0.01 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.0625" length="0.02"/></geometry>
      <material name="abb_dark_grey"/>
    </visual>
    <collision>
      <origin xyz="-0.02 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.07" length="0.04"/></geometry>
    </collision>
  </link>
  <link name="flange"/>
  <link name="tool0"/>

  <!-- joints: limits in rad, rad/s, N m -->
  <joint name="joint_1" type="revolute">
    <parent link="base_link"/>
    <child link="link_1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <!-- +180 / -180 deg, 175 deg/s -->
    <limit lower="-3.141592653589793" upper="3.141592653589793" velocity="3.0543261909900767" effort="1206.6"/>
  </joint>
  <joint name="joint_2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0.175 0 0.495" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <!-- +150 / -90 deg, 175 deg/s -->
    <limit lower="-1.5707963267948966" upper="2.6179938779914944" velocity="3.0543261909900767" effort="1206.6"/>
  </joint>
  <joint name="joint_3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="0 0 0.900" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <!-- +75 / -180 deg, 175 deg/s -->
    <limit lower="-3.141592653589793" upper="1.3089969389957472" velocity="3.0543261909900767" effort="1206.6"/>
  </joint>
  <joint name="joint_4" type="revolute">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="0 0 0.175" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <!-- +400 / -400 deg, 250 deg/s -->
    <limit lower="-6.981317007977318" upper="6.981317007977318" velocity="4.363323129985824" effort="1206.6"/>
  </joint>
  <joint name="joint_5" type="revolute">
    <parent link="link_4"/>
    <child link="link_5"/>
    <origin xyz="0.960 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <!-- +120 / -125 deg, 250 deg/s -->
    <limit lower="-2.181661564992912" upper="2.0943951023931953" velocity="4.363323129985824" effort="1206.6"/>
  </joint>
  <joint name="joint_6" type="revolute">
    <parent link="link_5"/>
    <child link="link_6"/>
    <origin xyz="0.135 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <!-- +400 / -400 deg, 360 deg/s -->
    <limit lower="-6.981317007977318" upper="6.981317007977318" velocity="6.283185307179586" effort="1206.6"/>
  </joint>
  <joint name="link_6-flange" type="fixed">
    <parent link="link_6"/>
    <child link="flange"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="flange-tool0" type="fixed">
    <parent link="flange"/>
    <child link="tool0"/>
    <origin xyz="0 0 0" rpy="0 1.5707963267948966 0"/>
  </joint>
</robot>
