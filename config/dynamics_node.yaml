# dynamics_node parameters (ROS 2 parameter file). Defaults shown, except
# realtime_priority: the node's built-in default is 0 (normal scheduling); this file raises it.
# A value outside its range stops the node with one line naming it (exit status 2).
# Not parameters (parabot_model.command_limits): a reference outside the joint limits or beyond
# 50 x the velocity/acceleration limits gets no command (ERROR); torques are clamped to each
# drive's peak_torque_nm of the robot config (WARN).
dynamics_node:
  ros__parameters:
    robot_config: ''                      # '' = the installed share/parabot_model/config/parabot.yaml
    effort_command_topic: /effort_controller/commands   # Float64MultiArray [joint1, joint2, joint5], N.m
    singularity_threshold: 0.05           # [0, 1] WARN below this singularity measure (0 = singular)
    expected_period_s: 0.004              # period of /parabot/reference (250 Hz)
    late_periods: 2.0                     # WARN: reference arrives > 2 periods after its stamp
    stale_periods: 25.0                   # STALE: no reference for > 25 periods (0.1 s)
    diagnostics_period_s: 1.0             # [0.05, 60] s report period (worse levels at once)
    realtime_priority: 10                 # [0, 99] SCHED_FIFO of the spinning thread (0 = normal); with
                                          # trajectory_node and robot_sim_node at SCHED_FIFO, a
                                          # normal-priority dynamics_node is starved and drops
