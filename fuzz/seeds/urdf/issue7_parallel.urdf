<?xml version="1.0"?>
<!-- armcal issue 7 test fixture: a UR-like arm whose joints 2, 3 and 4 are parallel
     (alpha = 0 between them) and whose joints 5 and 6 are antiparallel (alpha = 180 deg). -->
<robot name="parallel">
  <link name="base"/>
  <link name="shoulder"/>
  <link name="upper_arm"/>
  <link name="forearm"/>
  <link name="wrist1"/>
  <link name="wrist2"/>
  <link name="wrist3"/>
  <link name="tip"/>
  <joint name="shoulder_pan" type="revolute">
    <origin xyz="0 0 0.1625"/>
    <parent link="base"/>
    <child link="shoulder"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586"/>
  </joint>
  <joint name="shoulder_lift" type="revolute">
    <origin xyz="0 0.138 0" rpy="0 1.5707963267948966 0"/>
    <parent link="shoulder"/>
    <child link="upper_arm"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14" upper="3.14"/>
  </joint>
  <joint name="elbow" type="revolute">
    <origin xyz="0 -0.131 0.425"/>
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14" upper="3.14"/>
  </joint>
  <joint name="wrist_1" type="revolute">
    <origin xyz="0 0 0.3922" rpy="0 1.5707963267948966 0"/>
    <parent link="forearm"/>
    <child link="wrist1"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14" upper="3.14"/>
  </joint>
  <joint name="wrist_2" type="revolute">
    <origin xyz="0 0.127 0"/>
    <parent link="wrist1"/>
    <child link="wrist2"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14" upper="3.14"/>
  </joint>
  <joint name="wrist_3" type="revolute">
    <origin xyz="0.01 0 0.1"/>
    <parent link="wrist2"/>
    <child link="wrist3"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-3.14" upper="3.14"/>
  </joint>
  <joint name="probe" type="fixed">
    <origin xyz="0.015 0 -0.1"/>
    <parent link="wrist3"/>
    <child link="tip"/>
  </joint>
</robot>
