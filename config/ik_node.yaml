# ik_node parameters (ROS 2 parameter file). Defaults shown.
ik_node:
  ros__parameters:
    robot_config: ''                  # '' = the installed share/parabot_model/config/parabot.yaml
    orientation_tolerance_rad: 1.0e-5 # SolveIK: largest accepted distance (rad) to the closest
                                      # reachable orientation (4-DOF arm); ignored if position_only
    request_queue_depth: 1000         # SolveIK, ComputeFK: requests kept while busy (count; read-only);
                                      # rclpy's default 10 drops requests in a burst of clients
