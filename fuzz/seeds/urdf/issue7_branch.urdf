<?xml version="1.0"?>
<!-- armcal issue 7 test fixture: a six-joint arm (joint 1 continuous) with branches off the
     chain from base to tip: a camera on link 2, a gripper with prismatic and mimic fingers,
     and the chain continuing past the tip link. A <transmission> and a <gazebo> element
     name joints too. None of it is on the path, so all of it is ignored. -->
<robot name="branch">
  <link name="base"/>
  <link name="l1"/>
  <link name="l2"/>
  <link name="camera"/>
  <link name="l3"/>
  <link name="l4"/>
  <link name="l5"/>
  <link name="l6"/>
  <link name="tip"/>
  <link name="beyond"/>
  <link name="gripper"/>
  <link name="finger_left"/>
  <link name="finger_right"/>
  <joint name="j1" type="continuous">
    <origin xyz="0 0 0.3"/>
    <parent link="base"/>
    <child link="l1"/>
    <axis xyz="0 0 1"/>
  </joint>
  <joint name="camera_mount" type="revolute">
    <origin xyz="0.1 0 0.05"/>
    <parent link="l2"/>
    <child link="camera"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1" upper="1"/>
  </joint>
  <joint name="j2" type="revolute">
    <origin xyz="0 0.05 0" rpy="1.5707963267948966 0 0"/>
    <parent link="l1"/>
    <child link="l2"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2" upper="2"/>
  </joint>
  <joint name="j3" type="revolute">
    <origin xyz="0.5 0 0"/>
    <parent link="l2"/>
    <child link="l3"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5"/>
  </joint>
  <joint name="j4" type="revolute">
    <origin xyz="0.45 0 0.02" rpy="0 1.5707963267948966 0"/>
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
    <limit lower="-2" upper="2"/>
  </joint>
  <joint name="j6" type="revolute">
    <origin xyz="0.08 0 0" rpy="0 1.5707963267948966 0"/>
    <parent link="l5"/>
    <child link="l6"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3" upper="3"/>
  </joint>
  <joint name="to_tip" type="fixed">
    <origin xyz="0 0.01 0.06"/>
    <parent link="l6"/>
    <child link="tip"/>
  </joint>
  <joint name="past_tip" type="prismatic">
    <origin xyz="0 0 0.1"/>
    <parent link="tip"/>
    <child link="beyond"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="0.1"/>
  </joint>
  <joint name="gripper_mount" type="fixed">
    <origin xyz="0 0 0.02"/>
    <parent link="l6"/>
    <child link="gripper"/>
  </joint>
  <joint name="finger_left_joint" type="prismatic">
    <parent link="gripper"/>
    <child link="finger_left"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="0.04"/>
  </joint>
  <joint name="finger_right_joint" type="prismatic">
    <parent link="gripper"/>
    <child link="finger_right"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="0.04"/>
    <mimic joint="finger_left_joint"/>
  </joint>
  <transmission name="t1">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="j1">
      <hardwareInterface>EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="m1"/>
  </transmission>
  <gazebo reference="j3">
    <joint name="j3" type="prismatic"/>
  </gazebo>
</robot>
