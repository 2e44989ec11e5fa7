<?xml version="1.0"?>
<!-- armcal issue 7 test fixture: fixed joints before the first revolute joint (they go
     into the base pose), two in a row between revolute joints 3 and 4 (into link 3), and
     two after the last one (into the probe tip). -->
<robot name="fixed_between">
  <link name="world"/>
  <link name="stand"/>
  <link name="l0"/>
  <link name="l1"/>
  <link name="l2"/>
  <link name="l3"/>
  <link name="l3a"/>
  <link name="l3b"/>
  <link name="l4"/>
  <link name="l5"/>
  <link name="l6"/>
  <link name="flange"/>
  <link name="tip"/>
  <joint name="world_to_stand" type="fixed">
    <origin xyz="1.2 -0.4 0.05" rpy="0 0 0.5"/>
    <parent link="world"/>
    <child link="stand"/>
  </joint>
  <joint name="stand_to_l0" type="fixed">
    <origin xyz="0 0 0.7" rpy="0.02 -0.03 0"/>
    <parent link="stand"/>
    <child link="l0"/>
  </joint>
  <joint name="j1" type="revolute">
    <origin xyz="0 0 0.15"/>
    <parent link="l0"/>
    <child link="l1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14" upper="3.14"/>
  </joint>
  <joint name="j2" type="revolute">
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <parent link="l1"/>
    <child link="l2"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.9" upper="1.9"/>
  </joint>
  <joint name="j3" type="revolute">
    <origin xyz="0 -0.7 0" rpy="1.5707963267948966 0 0"/>
    <parent link="l2"/>
    <child link="l3"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14" upper="3.14"/>
  </joint>
  <joint name="l3_to_l3a" type="fixed">
    <origin xyz="0.08 0 0" rpy="0 0 0.25"/>
    <parent link="l3"/>
    <child link="l3a"/>
  </joint>
  <joint name="l3a_to_l3b" type="fixed">
    <origin xyz="0 0.01 0" rpy="1.5707963267948966 0 0"/>
    <parent link="l3a"/>
    <child link="l3b"/>
  </joint>
  <joint name="j4" type="revolute">
    <origin xyz="0 0 0"/>
    <parent link="l3b"/>
    <child link="l4"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5"/>
  </joint>
  <joint name="j5" type="revolute">
    <origin xyz="0 -0.55 0" rpy="-1.5707963267948966 0 0"/>
    <parent link="l4"/>
    <child link="l5"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14" upper="3.14"/>
  </joint>
  <joint name="j6" type="revolute">
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <parent link="l5"/>
    <child link="l6"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2" upper="2"/>
  </joint>
  <joint name="l6_to_flange" type="fixed">
    <origin xyz="0 0 0.1" rpy="0 0 -0.7853981633974483"/>
    <parent link="l6"/>
    <child link="flange"/>
  </joint>
  <joint name="flange_to_tip" type="fixed">
    <origin xyz="0.02 0.01 0.12" rpy="0.3 0 0"/>
    <parent link="flange"/>
    <child link="tip"/>
  </joint>
</robot>
