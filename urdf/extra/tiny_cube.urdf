<?xml version="1.0"?>
<!-- A 12 mm cube, 5 g: narrower than a finger (22 mm). In no object group; docs/grasp_planner.md (Limits). -->
<robot name="tiny_cube">
  <material name="tiny_cube_colour"><color rgba="0.9 0.9 0.9 1"/></material>
  <link name="tiny_cube">
    <inertial><origin xyz="0 0 0.006"/><mass value="0.005"/><inertia ixx="1.2e-07" ixy="0" ixz="0" iyy="1.2e-07" iyz="0" izz="1.2e-07"/></inertial>
    <visual><origin xyz="0 0 0.006"/><geometry><box size="0.012 0.012 0.012"/></geometry><material name="tiny_cube_colour"/></visual>
    <collision><origin xyz="0 0 0.006"/><geometry><box size="0.012 0.012 0.012"/></geometry></collision>
  </link>
</robot>
