<?xml version="1.0"?>
<!--
  simpl: URDF of the Franka Kitchen arm, generated from mjcf/kitchen/panda.xml (same link frames,
  joint axes, limits, masses, COMs, inertias) by a one-off conversion, so that FK to `end_effector`
  matches MuJoCo's site `end_effector` (tests/kitchen.rs checks it to a millimetre). Sources of the
  numbers: README.md §1.3 (frames, limits, damping, masses) and §1.8 (velocity limits).

  Root: panda0_link0 (the arm base). Its WORLD transform in the simpl kitchen (scene.xml/panda.xml):
    position (0, 0, 1.8) m, orientation yaw +1.57 rad about world z (MJCF quat 0.70738827 0 0 0.70682518,
    i.e. the reference's body euler "0 0 1.57", NOT exactly pi/2).
  Joint origins: rpy is fixed-axis roll-pitch-yaw (R = Rz(yaw) Ry(pitch) Rx(roll)), computed from
  the same rotation matrices as the MJCF body quaternions (which came from the reference's MuJoCo
  intrinsic-xyz euler values). link6/link7 are the kitchen model's non-standard frames (§1.3).
  Units: m, rad, kg, kg m^2, N / N m, rad/s (m/s).
  Not representable in URDF: finger armature 5 kg (MJCF), position-servo actuators (kp 870/120/500).
  Geometry (visual/collision) is omitted: this file is for kinematics/dynamics only.
  Velocity limits: Franka FCI dq_max (§1.8) for the arm; 0.2 m/s for the fingers is simpl's own choice
  (neither the reference nor the MuJoCo model gives a finger velocity limit).
-->
<robot name="panda_kitchen">
  <link name="panda0_link0">
    <inertial>
      <origin xyz="-0.02919 -0.00088 0.0566" rpy="0 0 0"/>
      <mass value="2.91242"/>
      <inertia ixx="0.012253" ixy="0" ixz="0" iyy="0.011364" iyz="0" izz="0.008278"/>
    </inertial>
  </link>
  <link name="panda0_link1">
    <inertial>
      <origin xyz="1e-05 -0.03127 -0.06937" rpy="0 0 0"/>
      <mass value="2.7063"/>
      <inertia ixx="0.016029" ixy="0" ixz="0" iyy="0.015028" iyz="0" izz="0.005332"/>
    </inertial>
  </link>
  <joint name="panda0_joint1" type="revolute">
    <parent link="panda0_link0"/>
    <child link="panda0_link1"/>
    <origin xyz="0 0 0.333" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/>
    <dynamics damping="100" friction="0"/>
  </joint>
  <link name="panda0_link2">
    <inertial>
      <origin xyz="-1e-05 -0.07032 0.03118" rpy="0 0 0"/>
      <mass value="2.73046"/>
      <inertia ixx="0.016372" ixy="0" ixz="0" iyy="0.015353" iyz="0" izz="0.005394"/>
    </inertial>
  </link>
  <joint name="panda0_joint2" type="revolute">
    <parent link="panda0_link1"/>
    <child link="panda0_link2"/>
    <origin xyz="0 0 0" rpy="-1.57079633 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.7628" upper="1.7628" effort="87" velocity="2.175"/>
    <dynamics damping="100" friction="0"/>
  </joint>
  <link name="panda0_link3">
    <inertial>
      <origin xyz="0.04435 0.02493 -0.03813" rpy="0 0 0"/>
      <mass value="2.04104"/>
      <inertia ixx="0.008705" ixy="0" ixz="0" iyy="0.008526" iyz="0" izz="0.003659"/>
    </inertial>
  </link>
  <joint name="panda0_joint3" type="revolute">
    <parent link="panda0_link2"/>
    <child link="panda0_link3"/>
    <origin xyz="0 -0.316 0" rpy="1.57079633 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/>
    <dynamics damping="100" friction="0"/>
  </joint>
  <link name="panda0_link4">
    <inertial>
      <origin xyz="-0.03855 0.03953 0.02472" rpy="0 0 0"/>
      <mass value="2.08129"/>
      <inertia ixx="0.009007" ixy="0" ixz="0" iyy="0.008832" iyz="0" izz="0.003773"/>
    </inertial>
  </link>
  <joint name="panda0_joint4" type="revolute">
    <parent link="panda0_link3"/>
    <child link="panda0_link4"/>
    <origin xyz="0.0825 0 0" rpy="1.57079633 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0718" upper="-0.4" effort="87" velocity="2.175"/>
    <dynamics damping="100" friction="0"/>
  </joint>
  <link name="panda0_link5">
    <inertial>
      <origin xyz="-6e-05 0.03841 -0.10997" rpy="0 0 0"/>
      <mass value="3.00049"/>
      <inertia ixx="0.026186" ixy="0" ixz="0" iyy="0.025242" iyz="0" izz="0.005348"/>
    </inertial>
  </link>
  <joint name="panda0_joint5" type="revolute">
    <parent link="panda0_link4"/>
    <child link="panda0_link5"/>
    <origin xyz="-0.0825 0.384 0" rpy="-1.57079633 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.61"/>
    <dynamics damping="10" friction="0"/>
  </joint>
  <link name="panda0_link6">
    <inertial>
      <origin xyz="0.051 0.00693 0.00617" rpy="0 0 0"/>
      <mass value="1.3235"/>
      <inertia ixx="0.004018" ixy="0" ixz="0" iyy="0.003285" iyz="0" izz="0.002079"/>
    </inertial>
  </link>
  <joint name="panda0_joint6" type="revolute">
    <parent link="panda0_link5"/>
    <child link="panda0_link6"/>
    <origin xyz="0 0 0" rpy="0.785398003 -1.56967016 0.785398003"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.6573" upper="2.1127" effort="12" velocity="2.61"/>
    <dynamics damping="10" friction="0"/>
  </joint>
  <link name="panda0_link7">
    <inertial>
      <origin xyz="0.00168 0.00168 0.12076" rpy="0 0 0"/>
      <mass value="1.01909"/>
      <inertia ixx="0.003502" ixy="0" ixz="0" iyy="0.00286" iyz="0" izz="0.001122"/>
    </inertial>
  </link>
  <joint name="panda0_joint7" type="revolute">
    <parent link="panda0_link6"/>
    <child link="panda0_link7"/>
    <origin xyz="0.088 0 0" rpy="1.56967016 -0.785399689 0.000796316245"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.61"/>
    <dynamics damping="10" friction="0"/>
  </joint>
  <link name="panda0_leftfinger">
    <inertial>
      <origin xyz="-1.57863e-05 0.0118731 0.0434103" rpy="-0.000717863906 -0.0884552642 1.57237676"/>
      <mass value="0.0927059"/>
      <inertia ixx="6.57134e-05" ixy="0" ixz="0" iyy="6.09611e-05" iyz="0" izz="1.09932e-05"/>
    </inertial>
  </link>
  <joint name="panda0_finger_joint1" type="prismatic">
    <parent link="panda0_link7"/>
    <child link="panda0_leftfinger"/>
    <origin xyz="0 0 0.1654" rpy="0 0 -0.785397007"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.0" upper="0.04" effort="70" velocity="0.2"/>
    <dynamics damping="100" friction="0"/>
  </joint>
  <link name="panda0_rightfinger">
    <inertial>
      <origin xyz="1.57863e-05 -0.0118731 0.0434103" rpy="0.000717863906 0.0884552642 1.57237676"/>
      <mass value="0.0927059"/>
      <inertia ixx="6.57134e-05" ixy="0" ixz="0" iyy="6.09611e-05" iyz="0" izz="1.09932e-05"/>
    </inertial>
  </link>
  <joint name="panda0_finger_joint2" type="prismatic">
    <parent link="panda0_link7"/>
    <child link="panda0_rightfinger"/>
    <origin xyz="0 0 0.1654" rpy="0 0 -0.785397007"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0.0" upper="0.04" effort="70" velocity="0.2"/>
    <dynamics damping="100" friction="0"/>
  </joint>
  <link name="end_effector"/>
  <!-- = MJCF site end_effector on link7: pos (0 0 0.21), euler (0 0 -0.785398) (§1.3) -->
  <joint name="end_effector_joint" type="fixed">
    <parent link="panda0_link7"/>
    <child link="end_effector"/>
    <origin xyz="0 0 0.21" rpy="0 0 -0.785398009"/>
  </joint>
</robot>
