<?xml version="1.0"?>
<!-- A 3 kg box, 80 x 35 x 30 mm, with pybullet's default friction: more than the 20 N grip holds in the lift
     (docs/trial.md, the grip force after a drop). In no object group; tests/test_trial.py uses it. -->
<robot name="heavy_box">
  <material name="heavy_box_colour"><color rgba="0.8 0.3 0.1 1"/></material>
  <link name="heavy_box">
    <inertial><origin xyz="0 0 0.015"/><mass value="3.0"/><inertia ixx="5.3e-04" ixy="0" ixz="0" iyy="1.8e-03" iyz="0" izz="1.9e-03"/></inertial>
    <visual><origin xyz="0 0 0.015"/><geometry><box size="0.08 0.035 0.03"/></geometry><material name="heavy_box_colour"/></visual>
    <collision><origin xyz="0 0 0.015"/><geometry><box size="0.08 0.035 0.03"/></geometry></collision>
  </link>
</robot>
