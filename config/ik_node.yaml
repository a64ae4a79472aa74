# ik_node parameters (ROS 2 parameter file). Defaults shown.
ik_node:
  ros__parameters:
    robot_config: ''        # '' = the installed share/parabot_model/config/parabot.yaml
