<?xml version="1.0"?>
<!-- armcal issue 7 test fixture: joint 6 of the chain mimics joint 5: refused. -->
<robot name="mimic">
  <link name="base"/>
  <link name="l1"/>
  <link name="l2"/>
  <link name="l3"/>
  <link name="l4"/>
  <link name="l5"/>
  <link name="l6"/>
  <joint name="j1" type="revolute">
    <origin xyz="0 0 0.2"/>
    <parent link="base"/>
    <child link="l1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3" upper="3"/>
  </joint>
  <joint name="j2" type="revolute">
    <origin xyz="0 0 0.1" rpy="1.5707963267948966 0 0"/>
    <parent link="l1"/>
    <child link="l2"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3" upper="3"/>
  </joint>
  <joint name="j3" type="revolute">
    <origin xyz="0.4 0 0"/>
    <parent link="l2"/>
    <child link="l3"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3" upper="3"/>
  </joint>
  <joint name="j4" type="revolute">
    <origin xyz="0.3 0 0" rpy="0 1.5707963267948966 0"/>
    <parent link="l3"/>
    <child link="l4"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3" upper="3"/>
  </joint>
  <joint name="j5" type="revolute">
    <origin xyz="0 0 0.1" rpy="0 -1.5707963267948966 0"/>
    <parent link="l4"/>
    <child link="l5"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3" upper="3"/>
  </joint>
  <joint name="j6" type="revolute">
    <origin xyz="0.1 0 0" rpy="0 1.5707963267948966 0"/>
    <parent link="l5"/>
    <child link="l6"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3" upper="3"/>
    <mimic joint="j5" multiplier="1" offset="0"/>
  </joint>
</robot>
