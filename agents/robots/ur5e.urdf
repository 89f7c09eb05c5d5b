<?xml version="1.0" encoding="UTF-8"?>
<!--
  Universal Robots UR5e: armada robot description.
  Written by hand for armada as plain URDF from UR's published DH table (no meshes, no xacro,
  no vendor files copied). Link names follow UR's own ROS description.

  GEOMETRY (metres, radians): standard DH, UR article "DH Parameters for calculations of
  kinematics and dynamics" (universal-robots.com), UR5e nominal values (no per-robot
  calibration):
      joint   d        a        alpha    theta offset
      1       0.1625   0        pi/2     0
      2       0       -0.425    0        0
      3       0       -0.3922   0        0
      4       0.1333   0        pi/2     0
      5       0.0997   0       -pi/2     0
      6       0.0996   0        0        0
    UR has no spherical wrist (d5, d6 offsets), so OPW does not apply; use the UR closed form
    or numeric IK.

  CONVENTIONS (URDF joint values = UR controller joint angles, in rad, no offsets, no sign flips)
    DH frame i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i) applied to frame i-1.
    URDF joint i has origin Tx(a_(i-1)) Rx(alpha_(i-1)) Tz(d_i) in the previous link frame and
    turns about its local +z, so link frame i = DH frame i * (Tx(a_i) Rx(alpha_i))^-1;
    wrist_3_link coincides with DH frame 6.
    base_link -> base_link_inertia is a fixed rotation of pi about z, as in UR's ROS
    description: base_link_inertia is the DH base frame, which is also the UR controller's
    "Base" frame. Hence
        FK(base_link -> tool0)         = Rz(pi) * DH(q)
        FK(base_link_inertia -> tool0) = DH(q)     (poses as the teach pendant shows them)
    Zero pose: the arm stretched horizontally along -x of base_link_inertia (+x of base_link).
    flange: REP-199 flange frame, x out of the flange (wrist_3_link rotated by
      rpy = (0, -pi/2, -pi/2)).
    tool0: z out of the flange, = wrist_3_link = DH frame 6 = the UR tool flange frame with a
      zero TCP offset (flange rotated by rpy = (pi/2, 0, pi/2)).

  LIMITS
    Position: UR5e technical specification, working range +/-360 deg on every joint, written
      as +/-2 pi. Exception: elbow_joint +/-pi; the elbow cannot physically turn further
      because the upper arm and forearm collide, and UR's own ROS description limits it the
      same way.
    Velocity: UR5e technical specification, 180 deg/s on every joint = pi rad/s.
    Effort: UR's joint sizes, size 3 (base, shoulder, elbow) 150 N m and size 1 (wrists) 28 N m,
      as in UR's ROS description joint limits.
    Inertial: masses and centres of mass from the same UR DH article (given there in DH frame
      i; written here in the URDF link frame, p_link = Tx(a_i) Rx(alpha_i) p_DH). UR calls the
      UR5e rotational inertia negligible and publishes none; the tensors below are a
      placeholder, a solid sphere of radius 0.05 m (I = 0.4 m r^2 = 0.001 m).
  Visuals are plain cylinders for orientation only (not the real shape).
-->
<robot name="ur5e">
  <!-- COLLISION: envelopes for armada's clearance checks, estimates sized from the published
       UR5e dimensions (base 149 mm across, link offsets as in the joints below) with a few
       millimetres' margin, not read from Universal Robots' dimension drawing: check them
       against it before relying on them. Base drum r 0.08 m, 0.09 m high; shoulder r 0.065 m; upper arm a
       capsule r 0.055 m over its 0.425 m; forearm r 0.05 m over 0.392 m; wrists r 0.05 m;
       flange disc r 0.04 m. -->
  <material name="ur_grey">
    <color rgba="0.75 0.75 0.75 1.0"/>
  </material>
  <material name="ur_blue">
    <color rgba="0.25 0.55 0.85 1.0"/>
  </material>

  <!-- links -->
  <link name="base_link"/>
  <link name="base_link_inertia">
    <visual>
      <origin xyz="0 0 0.045" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.09"/></geometry>
      <material name="ur_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.045" rpy="0 0 0"/>
      <geometry><cylinder radius="0.08" length="0.09"/></geometry>
    </collision>
  </link>
  <link name="shoulder_link">
    <inertial>
      <origin xyz="0 -0.00193 -0.02561" rpy="0 0 0"/>
      <mass value="3.761"/>
      <inertia ixx="0.003761" ixy="0" ixz="0" iyy="0.003761" iyz="0" izz="0.003761"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.12"/></geometry>
      <material name="ur_blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.065" length="0.15"/></geometry>
    </collision>
  </link>
  <link name="upper_arm_link">
    <inertial>
      <origin xyz="-0.2125 0 0.11336" rpy="0 0 0"/>
      <mass value="8.058"/>
      <inertia ixx="0.008058" ixy="0" ixz="0" iyy="0.008058" iyz="0" izz="0.008058"/>
    </inertial>
    <visual>
      <origin xyz="-0.2125 0 0.12" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.045" length="0.425"/></geometry>
      <material name="ur_grey"/>
    </visual>
    <collision>
      <origin xyz="-0.2125 0 0.12" rpy="0 1.5707963267948966 0"/>
      <geometry><capsule radius="0.055" length="0.425"/></geometry>
    </collision>
  </link>
  <link name="forearm_link">
    <inertial>
      <origin xyz="-0.2422 0 0.0265" rpy="0 0 0"/>
      <mass value="2.846"/>
      <inertia ixx="0.002846" ixy="0" ixz="0" iyy="0.002846" iyz="0" izz="0.002846"/>
    </inertial>
    <visual>
      <origin xyz="-0.1961 0 0.01" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.035" length="0.3922"/></geometry>
      <material name="ur_grey"/>
    </visual>
    <collision>
      <origin xyz="-0.1961 0 0.01" rpy="0 1.5707963267948966 0"/>
      <geometry><capsule radius="0.05" length="0.3922"/></geometry>
    </collision>
  </link>
  <link name="wrist_1_link">
    <inertial>
      <origin xyz="0 -0.01634 -0.0018" rpy="0 0 0"/>
      <mass value="1.37"/>
      <inertia ixx="0.00137" ixy="0" ixz="0" iyy="0.00137" iyz="0" izz="0.00137"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.09"/></geometry>
      <material name="ur_blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.11"/></geometry>
    </collision>
  </link>
  <link name="wrist_2_link">
    <inertial>
      <origin xyz="0 0.01634 -0.0018" rpy="0 0 0"/>
      <mass value="1.3"/>
      <inertia ixx="0.0013" ixy="0" ixz="0" iyy="0.0013" iyz="0" izz="0.0013"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.09"/></geometry>
      <material name="ur_blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.11"/></geometry>
    </collision>
  </link>
  <link name="wrist_3_link">
    <inertial>
      <origin xyz="0 0 -0.001159" rpy="0 0 0"/>
      <mass value="0.365"/>
      <inertia ixx="0.000365" ixy="0" ixz="0" iyy="0.000365" iyz="0" izz="0.000365"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.01" rpy="0 0 0"/>
      <geometry><cylinder radius="0.032" length="0.02"/></geometry>
      <material name="ur_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.015" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.03"/></geometry>
    </collision>
  </link>
  <link name="flange"/>
  <link name="tool0"/>

  <!-- joints: limits in rad, rad/s, N m -->
  <joint name="base_link-base_link_inertia" type="fixed">
    <parent link="base_link"/>
    <child link="base_link_inertia"/>
    <origin xyz="0 0 0" rpy="0 0 3.141592653589793"/>
  </joint>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link_inertia"/>
    <child link="shoulder_link"/>
    <!-- Tz(d1) -->
    <origin xyz="0 0 0.1625" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.141592653589793" effort="150"/>
  </joint>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <!-- Rx(alpha1 = pi/2) -->
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.141592653589793" effort="150"/>
  </joint>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <!-- Tx(a2) -->
    <origin xyz="-0.425 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" velocity="3.141592653589793" effort="150"/>
  </joint>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_1_link"/>
    <!-- Tx(a3) Tz(d4) -->
    <origin xyz="-0.3922 0 0.1333" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.141592653589793" effort="28"/>
  </joint>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/>
    <child link="wrist_2_link"/>
    <!-- Rx(alpha4 = pi/2) Tz(d5): translation Rx(pi/2) (0, 0, d5) = (0, -d5, 0) -->
    <origin xyz="0 -0.0997 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.141592653589793" effort="28"/>
  </joint>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/>
    <child link="wrist_3_link"/>
    <!-- Rx(alpha5 = -pi/2) Tz(d6): translation Rx(-pi/2) (0, 0, d6) = (0, d6, 0) -->
    <origin xyz="0 0.0996 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.141592653589793" effort="28"/>
  </joint>
  <joint name="wrist_3-flange" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="flange"/>
    <origin xyz="0 0 0" rpy="0 -1.5707963267948966 -1.5707963267948966"/>
  </joint>
  <joint name="flange-tool0" type="fixed">
    <parent link="flange"/>
    <child link="tool0"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 1.5707963267948966"/>
  </joint>
</robot>
