<?xml version="1.0"?>
<!-- armcal issue 7 test fixture: not well-formed XML: the <origin> element on line 10 is
     not closed, so the parser finds </joint> where it expects </origin> (line 14). -->
<robot name="malformed">
  <link name="base"/>
  <link name="l1"/>
  <joint name="j1" type="revolute">
    <parent link="base"/>
    <child link="l1"/>
    <origin xyz="0 0 0.2">
    <axis xyz="0 0 1"/>
    <limit lower="-3" upper="3"/>
    <!-- the next line closes <joint> while <origin> is still open -->
  </joint>
</robot>
