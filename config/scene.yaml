# Planning scene of the pick-and-place demo (parabot_model/planning_scene.py), base_link, SI.
# box size = x, y, z extents; sphere radius; cylinder radius and height along its z axis;
# rpy = URDF fixed-axis roll, pitch, yaw (rad), optional. Loaded by the nodes that plan
# (parameter scene_config) and changed at run time with the service /parabot/apply_scene.
objects:
  # the work table: its top at z = 0, below the pick (0.35, -0.30, 0.12) and the place
  # (0.35, 0.30, 0.12) of the demo
  - {id: table, type: box, size: [0.5, 1.0, 0.04], xyz: [0.45, 0.0, -0.02], rpy: [0, 0, 0]}
  # a fixture between pick and place, taller than the straight joint move passes
  - {id: fixture, type: box, size: [0.1, 0.1, 0.4], xyz: [0.42, 0.0, 0.2], rpy: [0, 0, 0]}
