<?xml version="1.0"?>
<robot name="pcc_augmented">
  <link name="world"/>
  <link name="S0"/>
  <joint name="world_to_S0" type="fixed">
    <parent link="world"/>
    <child link="S0"/>
    <origin xyz="0.0 0.0 0.0" rpy="3.141592653589793 0.0 0.0"/>
  </joint>
  <link name="seg1_l1"/>
  <joint name="seg1_j1" type="revolute">
    <parent link="S0"/>
    <child link="seg1_l1"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000.0" upper="1000.0" effort="1000" velocity="1000"/>
  </joint>
  <link name="seg1_l2"/>
  <joint name="seg1_j2" type="revolute">
    <parent link="seg1_l1"/>
    <child link="seg1_l2"/>
    <origin xyz="0.0 0.0 0.0" rpy="-1.570796326794897 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000.0" upper="1000.0" effort="1000" velocity="1000"/>
  </joint>
  <link name="seg1_l3"/>
  <joint name="seg1_j3" type="prismatic">
    <parent link="seg1_l2"/>
    <child link="seg1_l3"/>
    <origin xyz="0.0 0.0 0.0" rpy="1.570796326794897 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="0.25" effort="1000" velocity="1000"/>
  </joint>
  <link name="seg1_l4"/>
  <joint name="seg1_j4" type="revolute">
    <parent link="seg1_l3"/>
    <child link="seg1_l4"/>
    <origin xyz="0.0 0.0 0.0" rpy="-1.570796326794897 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000.0" upper="1000.0" effort="1000" velocity="1000"/>
  </joint>
  <link name="seg1_l5">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.25"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="seg1_j5" type="revolute">
    <parent link="seg1_l4"/>
    <child link="seg1_l5"/>
    <origin xyz="0.0 0.0 0.0" rpy="1.570796326794897 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000.0" upper="1000.0" effort="1000" velocity="1000"/>
  </joint>
  <link name="seg1_l6"/>
  <joint name="seg1_j6" type="revolute">
    <parent link="seg1_l5"/>
    <child link="seg1_l6"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000.0" upper="1000.0" effort="1000" velocity="1000"/>
  </joint>
  <link name="seg1_l7"/>
  <joint name="seg1_j7" type="revolute">
    <parent link="seg1_l6"/>
    <child link="seg1_l7"/>
    <origin xyz="0.0 0.0 0.0" rpy="-1.570796326794897 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000.0" upper="1000.0" effort="1000" velocity="1000"/>
  </joint>
  <link name="seg1_l8"/>
  <joint name="seg1_j8" type="prismatic">
    <parent link="seg1_l7"/>
    <child link="seg1_l8"/>
    <origin xyz="0.0 0.0 0.0" rpy="1.570796326794897 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="0.25" effort="1000" velocity="1000"/>
  </joint>
  <link name="seg1_l9"/>
  <joint name="seg1_j9" type="revolute">
    <parent link="seg1_l8"/>
    <child link="seg1_l9"/>
    <origin xyz="0.0 0.0 0.0" rpy="-1.570796326794897 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000.0" upper="1000.0" effort="1000" velocity="1000"/>
  </joint>
  <link name="seg1_l10"/>
  <joint name="seg1_j10" type="revolute">
    <parent link="seg1_l9"/>
    <child link="seg1_l10"/>
    <origin xyz="0.0 0.0 0.0" rpy="1.570796326794897 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000.0" upper="1000.0" effort="1000" velocity="1000"/>
  </joint>
  <link name="S1"/>
  <joint name="seg1_end" type="fixed">
    <parent link="seg1_l10"/>
    <child link="S1"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
  </joint>
  <link name="seg2_l1"/>
  <joint name="seg2_j1" type="revolute">
    <parent link="S1"/>
    <child link="seg2_l1"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000.0" upper="1000.0" effort="1000" velocity="1000"/>
  </joint>
  <link name="seg2_l2"/>
  <joint name="seg2_j2" type="revolute">
    <parent link="seg2_l1"/>
    <child link="seg2_l2"/>
    <origin xyz="0.0 0.0 0.0" rpy="-1.570796326794897 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000.0" upper="1000.0" effort="1000" velocity="1000"/>
  </joint>
  <link name="seg2_l3"/>
  <joint name="seg2_j3" type="prismatic">
    <parent link="seg2_l2"/>
    <child link="seg2_l3"/>
    <origin xyz="0.0 0.0 0.0" rpy="1.570796326794897 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="0.25" effort="1000" velocity="1000"/>
  </joint>
  <link name="seg2_l4"/>
  <joint name="seg2_j4" type="revolute">
    <parent link="seg2_l3"/>
    <child link="seg2_l4"/>
    <origin xyz="0.0 0.0 0.0" rpy="-1.570796326794897 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000.0" upper="1000.0" effort="1000" velocity="1000"/>
  </joint>
  <link name="seg2_l5">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.25"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="seg2_j5" type="revolute">
    <parent link="seg2_l4"/>
    <child link="seg2_l5"/>
    <origin xyz="0.0 0.0 0.0" rpy="1.570796326794897 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000.0" upper="1000.0" effort="1000" velocity="1000"/>
  </joint>
  <link name="seg2_l6"/>
  <joint name="seg2_j6" type="revolute">
    <parent link="seg2_l5"/>
    <child link="seg2_l6"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000.0" upper="1000.0" effort="1000" velocity="1000"/>
  </joint>
  <link name="seg2_l7"/>
  <joint name="seg2_j7" type="revolute">
    <parent link="seg2_l6"/>
    <child link="seg2_l7"/>
    <origin xyz="0.0 0.0 0.0" rpy="-1.570796326794897 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000.0" upper="1000.0" effort="1000" velocity="1000"/>
  </joint>
  <link name="seg2_l8"/>
  <joint name="seg2_j8" type="prismatic">
    <parent link="seg2_l7"/>
    <child link="seg2_l8"/>
    <origin xyz="0.0 0.0 0.0" rpy="1.570796326794897 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="0.25" effort="1000" velocity="1000"/>
  </joint>
  <link name="seg2_l9"/>
  <joint name="seg2_j9" type="revolute">
    <parent link="seg2_l8"/>
    <child link="seg2_l9"/>
    <origin xyz="0.0 0.0 0.0" rpy="-1.570796326794897 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000.0" upper="1000.0" effort="1000" velocity="1000"/>
  </joint>
  <link name="seg2_l10"/>
  <joint name="seg2_j10" type="revolute">
    <parent link="seg2_l9"/>
    <child link="seg2_l10"/>
    <origin xyz="0.0 0.0 0.0" rpy="1.570796326794897 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000.0" upper="1000.0" effort="1000" velocity="1000"/>
  </joint>
  <link name="S2"/>
  <joint name="seg2_end" type="fixed">
    <parent link="seg2_l10"/>
    <child link="S2"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
  </joint>
  <link name="seg3_l1"/>
  <joint name="seg3_j1" type="revolute">
    <parent link="S2"/>
    <child link="seg3_l1"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000.0" upper="1000.0" effort="1000" velocity="1000"/>
  </joint>
  <link name="seg3_l2"/>
  <joint name="seg3_j2" type="revolute">
    <parent link="seg3_l1"/>
    <child link="seg3_l2"/>
    <origin xyz="0.0 0.0 0.0" rpy="-1.570796326794897 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000.0" upper="1000.0" effort="1000" velocity="1000"/>
  </joint>
  <link name="seg3_l3"/>
  <joint name="seg3_j3" type="prismatic">
    <parent link="seg3_l2"/>
    <child link="seg3_l3"/>
    <origin xyz="0.0 0.0 0.0" rpy="1.570796326794897 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="0.25" effort="1000" velocity="1000"/>
  </joint>
  <link name="seg3_l4"/>
  <joint name="seg3_j4" type="revolute">
    <parent link="seg3_l3"/>
    <child link="seg3_l4"/>
    <origin xyz="0.0 0.0 0.0" rpy="-1.570796326794897 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000.0" upper="1000.0" effort="1000" velocity="1000"/>
  </joint>
  <link name="seg3_l5">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.25"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="seg3_j5" type="revolute">
    <parent link="seg3_l4"/>
    <child link="seg3_l5"/>
    <origin xyz="0.0 0.0 0.0" rpy="1.570796326794897 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000.0" upper="1000.0" effort="1000" velocity="1000"/>
  </joint>
  <link name="seg3_l6"/>
  <joint name="seg3_j6" type="revolute">
    <parent link="seg3_l5"/>
    <child link="seg3_l6"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000.0" upper="1000.0" effort="1000" velocity="1000"/>
  </joint>
  <link name="seg3_l7"/>
  <joint name="seg3_j7" type="revolute">
    <parent link="seg3_l6"/>
    <child link="seg3_l7"/>
    <origin xyz="0.0 0.0 0.0" rpy="-1.570796326794897 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000.0" upper="1000.0" effort="1000" velocity="1000"/>
  </joint>
  <link name="seg3_l8"/>
  <joint name="seg3_j8" type="prismatic">
    <parent link="seg3_l7"/>
    <child link="seg3_l8"/>
    <origin xyz="0.0 0.0 0.0" rpy="1.570796326794897 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="0.25" effort="1000" velocity="1000"/>
  </joint>
  <link name="seg3_l9"/>
  <joint name="seg3_j9" type="revolute">
    <parent link="seg3_l8"/>
    <child link="seg3_l9"/>
    <origin xyz="0.0 0.0 0.0" rpy="-1.570796326794897 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000.0" upper="1000.0" effort="1000" velocity="1000"/>
  </joint>
  <link name="seg3_l10"/>
  <joint name="seg3_j10" type="revolute">
    <parent link="seg3_l9"/>
    <child link="seg3_l10"/>
    <origin xyz="0.0 0.0 0.0" rpy="1.570796326794897 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000.0" upper="1000.0" effort="1000" velocity="1000"/>
  </joint>
  <link name="S3"/>
  <joint name="seg3_end" type="fixed">
    <parent link="seg3_l10"/>
    <child link="S3"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
  </joint>
  <link name="seg4_l1"/>
  <joint name="seg4_j1" type="revolute">
    <parent link="S3"/>
    <child link="seg4_l1"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000.0" upper="1000.0" effort="1000" velocity="1000"/>
  </joint>
  <link name="seg4_l2"/>
  <joint name="seg4_j2" type="revolute">
    <parent link="seg4_l1"/>
    <child link="seg4_l2"/>
    <origin xyz="0.0 0.0 0.0" rpy="-1.570796326794897 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000.0" upper="1000.0" effort="1000" velocity="1000"/>
  </joint>
  <link name="seg4_l3"/>
  <joint name="seg4_j3" type="prismatic">
    <parent link="seg4_l2"/>
    <child link="seg4_l3"/>
    <origin xyz="0.0 0.0 0.0" rpy="1.570796326794897 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="0.25" effort="1000" velocity="1000"/>
  </joint>
  <link name="seg4_l4"/>
  <joint name="seg4_j4" type="revolute">
    <parent link="seg4_l3"/>
    <child link="seg4_l4"/>
    <origin xyz="0.0 0.0 0.0" rpy="-1.570796326794897 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000.0" upper="1000.0" effort="1000" velocity="1000"/>
  </joint>
  <link name="seg4_l5">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.25"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="seg4_j5" type="revolute">
    <parent link="seg4_l4"/>
    <child link="seg4_l5"/>
    <origin xyz="0.0 0.0 0.0" rpy="1.570796326794897 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000.0" upper="1000.0" effort="1000" velocity="1000"/>
  </joint>
  <link name="seg4_l6"/>
  <joint name="seg4_j6" type="revolute">
    <parent link="seg4_l5"/>
    <child link="seg4_l6"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000.0" upper="1000.0" effort="1000" velocity="1000"/>
  </joint>
  <link name="seg4_l7"/>
  <joint name="seg4_j7" type="revolute">
    <parent link="seg4_l6"/>
    <child link="seg4_l7"/>
    <origin xyz="0.0 0.0 0.0" rpy="-1.570796326794897 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000.0" upper="1000.0" effort="1000" velocity="1000"/>
  </joint>
  <link name="seg4_l8"/>
  <joint name="seg4_j8" type="prismatic">
    <parent link="seg4_l7"/>
    <child link="seg4_l8"/>
    <origin xyz="0.0 0.0 0.0" rpy="1.570796326794897 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="0.25" effort="1000" velocity="1000"/>
  </joint>
  <link name="seg4_l9"/>
  <joint name="seg4_j9" type="revolute">
    <parent link="seg4_l8"/>
    <child link="seg4_l9"/>
    <origin xyz="0.0 0.0 0.0" rpy="-1.570796326794897 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000.0" upper="1000.0" effort="1000" velocity="1000"/>
  </joint>
  <link name="seg4_l10"/>
  <joint name="seg4_j10" type="revolute">
    <parent link="seg4_l9"/>
    <child link="seg4_l10"/>
    <origin xyz="0.0 0.0 0.0" rpy="1.570796326794897 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000.0" upper="1000.0" effort="1000" velocity="1000"/>
  </joint>
  <link name="S4"/>
  <joint name="seg4_end" type="fixed">
    <parent link="seg4_l10"/>
    <child link="S4"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
  </joint>
</robot>
