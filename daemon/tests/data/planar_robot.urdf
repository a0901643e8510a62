<?xml version="1.0"?>
<!-- A small differential-drive robot for frametree's tests: a laser on a mast, a camera
     pitched down at the floor, a caster, and two driven wheels. -->
<robot name="planar_bot">
  <link name="base_link"/>
  <link name="laser"/>
  <link name="camera"/>
  <link name="caster"/>
  <link name="wheel_left"/>
  <link name="wheel_right"/>

  <!-- 0.2 m ahead, 0.3 m up, facing forward: planar (z is dropped). -->
  <joint name="laser_mount" type="fixed">
    <parent link="base_link"/>
    <child link="laser"/>
    <origin xyz="0.2 0 0.3" rpy="0 0 0"/>
  </joint>

  <!-- 0.15 m ahead, turned 0.1 rad left, pitched 0.4 rad down at the floor: not planar. -->
  <joint name="camera_mount" type="fixed">
    <parent link="base_link"/>
    <child link="camera"/>
    <origin xyz="0.15 0.02 0.25" rpy="0 0.4 0.1"/>
  </joint>

  <joint name="caster_mount" type="fixed">
    <parent link="base_link"/>
    <child link="caster"/>
    <origin xyz="-0.18 0 -0.05" rpy="0 0 0"/>
  </joint>

  <joint name="wheel_left_joint" type="continuous">
    <parent link="base_link"/>
    <child link="wheel_left"/>
    <origin xyz="0 0.16 0" rpy="-1.5708 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>

  <joint name="wheel_right_joint" type="continuous">
    <parent link="base_link"/>
    <child link="wheel_right"/>
    <origin xyz="0 -0.16 0" rpy="-1.5708 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
</robot>
