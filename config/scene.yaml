# Planning scene of the pick-and-place demo (parabot_model/planning_scene.py), base_link, SI.
# box size = x, y, z extents; sphere radius; cylinder radius and height along its z axis;
# rpy = URDF fixed-axis roll, pitch, yaw (rad), optional. Loaded by the nodes that plan
# (parameter scene_config) and changed at run time with the service /parabot/apply_scene.
objects:
  # the work table: its top at z = -0.05 (below the shoulder motors, which reach z = -0.037
  # and x = 0.157 as joint1 turns), under the pick (0.35, -0.30, 0.12) and the place
  # (0.35, 0.30, 0.12) of the demo
  - {id: table, type: box, size: [0.5, 1.0, 0.04], xyz: [0.5, 0.0, -0.07], rpy: [0, 0, 0]}
  # a fixture on the table between pick and place, 0.35 m tall: the straight joint move
  # from above the pick to above the place (z = 0.30) runs into it
  - {id: fixture, type: box, size: [0.1, 0.1, 0.35], xyz: [0.42, 0.0, 0.125], rpy: [0, 0, 0]}
