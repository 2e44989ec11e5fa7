<?xml version="1.0"?>
<!-- armcal issue 7 test fixture: six revolute joints, several with negative axes (the
     joint angle is then measured the other way round), origins with all three rpy angles. -->
<robot name="negative_axes">
  <link name="base"/>
  <link name="l1"/>
  <link name="l2"/>
  <link name="l3"/>
  <link name="l4"/>
  <link name="l5"/>
  <link name="l6"/>
  <link name="tip"/>
  <joint name="j1" type="revolute">
    <origin xyz="0.01 -0.02 0.25" rpy="0 0 0.3"/>
    <parent link="base"/>
    <child link="l1"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-3.1" upper="3.1" effort="1" velocity="1"/>
  </joint>
  <joint name="j2" type="revolute">
    <origin xyz="0.05 0 0.1" rpy="-1.5707963267948966 0 0"/>
    <parent link="l1"/>
    <child link="l2"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/>
  </joint>
  <joint name="j3" type="revolute">
    <origin xyz="0.6 0.02 -0.01" rpy="0.1 -0.2 0.3"/>
    <parent link="l2"/>
    <child link="l3"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-2.5" upper="2.5" effort="1" velocity="1"/>
  </joint>
  <joint name="j4" type="revolute">
    <origin xyz="0 0.5 0.03" rpy="1.5707963267948966 0 1.5707963267948966"/>
    <parent link="l3"/>
    <child link="l4"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-2.6" upper="0.4" effort="1" velocity="1"/>
  </joint>
  <joint name="j5" type="revolute">
    <origin xyz="-0.04 0 0.2" rpy="0 1.2 0"/>
    <parent link="l4"/>
    <child link="l5"/>
    <axis xyz="0 -0.6 -0.8"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/>
  </joint>
  <joint name="j6" type="revolute">
    <origin xyz="0 0 0.08" rpy="3.141592653589793 0 0"/>
    <parent link="l5"/>
    <child link="l6"/>
    <axis xyz="-0.48 0 -0.64"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/>
  </joint>
  <joint name="probe" type="fixed">
    <origin xyz="0.012 -0.003 0.15" rpy="0.5 0.5 0.5"/>
    <parent link="l6"/>
    <child link="tip"/>
  </joint>
</robot>
