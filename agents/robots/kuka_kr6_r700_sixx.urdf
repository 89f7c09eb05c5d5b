<?xml version="1.0" encoding="UTF-8"?>
<!--
  KUKA KR 6 R700 sixx (KR AGILUS): armada robot description.
  Written by hand for armada from published parameters (no meshes, no vendor files copied).

  GEOMETRY (metres)
    OPW parameters of this arm (Brandstoetter, Angerer, Hofbaur, "An analytical solution of the
    inverse kinematics problem of industrial serial manipulators with an ortho-parallel basis
    and a spherical wrist", Austrian Robotics Workshop 2014), as published for the
    KR 6 R700 sixx in the opw_kinematics / rs-opw-kinematics parameter sets and in armada's
    design brief section 3:
      a1 = 0.025   a2 = -0.035   b = 0   c1 = 0.400   c2 = 0.315   c3 = 0.365   c4 = 0.080
    Cross-check: the reach to the wrist centre, a1 + c2 + hypot(c3, a2) = 0.7067 m, matches
    the 706.7 mm maximum reach of the KUKA specification; the flange centre at the all-zero
    pose is at x = a1 + c2 + c3 + c4 = 0.785, z = c1 - a2 = 0.435.

  CONVENTIONS (URDF joint values = KUKA controller axis angles A1..A6, in rad)
    Zero pose = KUKA axis zero: link arm (A2) horizontal pointing +x, arm (A3) in line with it,
    wrist straight; KUKA's usual HOME {A1 0, A2 -90, A3 90, A4 0, A5 0, A6 0} then has the link
    arm vertical and the arm horizontal.
    KUKA positive directions, chosen through the axis signs so no sign flip is needed in the
    joint values: joint_a1 about -z (A1 positive is clockwise seen from above), joint_a2 and
    joint_a3 about +y (negative A2 raises the link arm), joint_a4 about -x, joint_a5 about +y,
    joint_a6 about -x (axes given in the base frame at the zero pose; every link frame is
    parallel to base_link at the zero pose).
    OPW mapping: theta_i = sign_i * q_i - offset_i with
      offsets = (0, -pi/2, 0, 0, 0, 0), signs = (-1, 1, 1, -1, 1, -1)
    i.e. theta_1 = -q_1, theta_2 = q_2 + pi/2, theta_3 = q_3, theta_4 = -q_4, theta_5 = q_5,
    theta_6 = -q_6 (OPW's zero is the "candle" pose with both arms vertical).
    joint_a1 sits at the base origin; joint_a2 at (a1, b, c1); joint_a3 at c2 along the link
    arm (+x at zero); joint_a4 at -a2 above joint_a3 (the arm axis); joint_a5 at c3 along the
    arm; joint_a6 at c4 beyond joint_a5, at the flange face.
    flange: REP-199 / ROS-Industrial flange frame, x out of the flange, = link_6 frame. KUKA's
      $FLANGE / $TOOL frames also take x as the working direction, so a KUKA pose
      (X, Y, Z, A, B, C) with a null tool is meant to describe `flange`, not tool0 (x matches
      by construction; y and z at the zero pose are taken parallel to the base frame, which
      we have not checked on a controller).
    tool0: z out of the flange, x pointing down (-z of base) at the zero pose: the cross-vendor
      tool0 convention armada uses for every arm, and exactly OPW's end-effector frame.
      tool0 = flange rotated +pi/2 about y.

  LIMITS
    Axis range and speed with rated payload: KUKA Roboter GmbH, "KR AGILUS sixx, With W and C
    Variants, Specification" (Spez KR AGILUS sixx V12, 26.03.2015), section "Axis data",
    KR 6 R700 sixx:
      A1  +170 / -170 deg   360 deg/s
      A2   +45 / -190 deg   300 deg/s
      A3  +156 / -120 deg   360 deg/s
      A4  +185 / -185 deg   381 deg/s
      A5  +120 / -120 deg   388 deg/s
      A6  +350 / -350 deg   615 deg/s   (range beyond 2 pi is intended)
    Read from secondary copies of that table (ROS-Industrial kuka_kr6_support, which cites the
    V12 specification, and other tabulations, which agree); check them against the
    specification of your robot.
    effort: KUKA publishes no per-axis torque rating in that table. Every joint carries the
      same nominal figure, the static moment of the maximum payload at full reach:
      6 kg * 9.81 m/s^2 * 0.7067 m = 41.6 N m. armada does not use effort; do not use it for
      dynamics.
  Visuals are plain cylinders for orientation only (not the real shape).
-->
<robot name="kuka_kr6_r700_sixx">
  <!-- COLLISION: envelopes for armada's clearance checks, estimates sized from the OPW lengths
       above and the 0.32 m square foot (base drum r 0.23 m), not read from KUKA's dimension
       drawing: check them against it before relying on them. Turret r 0.12 m; lower arm,
       elbow/A4 housing and forearm capsules r 0.08, 0.075 and 0.06 m (the forearm's up to
       0.33 m from axis 4, the wrist sphere beyond); wrist sphere r 0.065 m;
       flange disc r 0.04 m. -->
  <material name="kuka_orange">
    <color rgba="1.0 0.5 0.0 1.0"/>
  </material>
  <material name="kuka_black">
    <color rgba="0.05 0.05 0.05 1.0"/>
  </material>

  <!-- links -->
  <link name="base_link">
    <visual>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.1" length="0.2"/></geometry>
      <material name="kuka_black"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.23" length="0.20"/></geometry>
    </collision>
  </link>
  <link name="link_1">
    <visual>
      <origin xyz="0.0125 0 0.3" rpy="0 0 0"/>
      <geometry><cylinder radius="0.08" length="0.2"/></geometry>
      <material name="kuka_orange"/>
    </visual>
    <collision>
      <origin xyz="0.02 0 0.33" rpy="0 0 0"/>
      <geometry><cylinder radius="0.12" length="0.26"/></geometry>
    </collision>
  </link>
  <link name="link_2">
    <visual>
      <origin xyz="0.1575 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.045" length="0.315"/></geometry>
      <material name="kuka_orange"/>
    </visual>
    <collision>
      <origin xyz="0.1575 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><capsule radius="0.08" length="0.315"/></geometry>
    </collision>
  </link>
  <link name="link_3">
    <visual>
      <origin xyz="0 0 0.0175" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.035"/></geometry>
      <material name="kuka_orange"/>
    </visual>
    <collision>
      <origin xyz="-0.02 0 0.035" rpy="0 1.5707963267948966 0"/>
      <geometry><capsule radius="0.075" length="0.14"/></geometry>
    </collision>
  </link>
  <link name="link_4">
    <visual>
      <origin xyz="0.1825 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.035" length="0.365"/></geometry>
      <material name="kuka_orange"/>
    </visual>
    <collision>
      <origin xyz="0.17 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><capsule radius="0.06" length="0.20"/></geometry>
    </collision>
  </link>
  <link name="link_5">
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.03" length="0.07"/></geometry>
      <material name="kuka_orange"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.065"/></geometry>
    </collision>
  </link>
  <link name="link_6">
    <visual>
      <origin xyz="-0.005 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.02" length="0.01"/></geometry>
      <material name="kuka_black"/>
    </visual>
    <collision>
      <origin xyz="-0.01 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.04" length="0.02"/></geometry>
    </collision>
  </link>
  <link name="flange"/>
  <link name="tool0"/>

  <!-- joints: limits in rad, rad/s, N m -->
  <joint name="joint_a1" type="revolute">
    <parent link="base_link"/>
    <child link="link_1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <!-- +170 / -170 deg, 360 deg/s -->
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" velocity="6.283185307179586" effort="41.6"/>
  </joint>
  <joint name="joint_a2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0.025 0 0.400" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <!-- +45 / -190 deg, 300 deg/s -->
    <limit lower="-3.3161255787892263" upper="0.7853981633974483" velocity="5.235987755982989" effort="41.6"/>
  </joint>
  <joint name="joint_a3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="0.315 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <!-- +156 / -120 deg, 360 deg/s -->
    <limit lower="-2.0943951023931953" upper="2.722713633111154" velocity="6.283185307179586" effort="41.6"/>
  </joint>
  <joint name="joint_a4" type="revolute">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="0 0 0.035" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <!-- +185 / -185 deg, 381 deg/s -->
    <limit lower="-3.2288591161895095" upper="3.2288591161895095" velocity="6.649704450098396" effort="41.6"/>
  </joint>
  <joint name="joint_a5" type="revolute">
    <parent link="link_4"/>
    <child link="link_5"/>
    <origin xyz="0.365 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <!-- +120 / -120 deg, 388 deg/s -->
    <limit lower="-2.0943951023931953" upper="2.0943951023931953" velocity="6.771877497737998" effort="41.6"/>
  </joint>
  <joint name="joint_a6" type="revolute">
    <parent link="link_5"/>
    <child link="link_6"/>
    <origin xyz="0.080 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <!-- +350 / -350 deg, 615 deg/s -->
    <limit lower="-6.1086523819801535" upper="6.1086523819801535" velocity="10.733774899765127" effort="41.6"/>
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
