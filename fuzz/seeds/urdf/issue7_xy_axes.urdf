<?xml version="1.0"?>
<!-- armcal issue 7 test fixture: seven revolute joints whose axes lie along x or y of
     their frames (one of them written with length 2: axes are normalised). -->
<robot name="xy_axes">
  <link name="base"/>
  <link name="l1"/>
  <link name="l2"/>
  <link name="l3"/>
  <link name="l4"/>
  <link name="l5"/>
  <link name="l6"/>
  <link name="l7"/>
  <link name="tip"/>
  <joint name="j1" type="revolute">
    <origin xyz="0 0 0.2"/>
    <parent link="base"/>
    <child link="l1"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3" upper="3"/>
  </joint>
  <joint name="j2" type="revolute">
    <origin xyz="0.1 0 0.1"/>
    <parent link="l1"/>
    <child link="l2"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5"/>
  </joint>
  <joint name="j3" type="revolute">
    <origin xyz="0 0 0.45" rpy="0 0.4 0"/>
    <parent link="l2"/>
    <child link="l3"/>
    <axis xyz="0 2 0"/>
    <limit lower="-3" upper="3"/>
  </joint>
  <joint name="j4" type="revolute">
    <origin xyz="0.02 0.03 0.4" rpy="0.2 0 0"/>
    <parent link="l3"/>
    <child link="l4"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2.5" upper="2.5"/>
  </joint>
  <joint name="j5" type="revolute">
    <origin xyz="0 0 0.3"/>
    <parent link="l4"/>
    <child link="l5"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3" upper="3"/>
  </joint>
  <joint name="j6" type="revolute">
    <origin xyz="0 0.01 0.1" rpy="0 0 1.5707963267948966"/>
    <parent link="l5"/>
    <child link="l6"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2" upper="2"/>
  </joint>
  <joint name="j7" type="revolute">
    <origin xyz="0.05 0 0.05"/>
    <parent link="l6"/>
    <child link="l7"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3" upper="3"/>
  </joint>
  <joint name="probe" type="fixed">
    <origin xyz="0 0.02 0.12"/>
    <parent link="l7"/>
    <child link="tip"/>
  </joint>
</robot>
