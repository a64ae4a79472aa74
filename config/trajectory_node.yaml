# trajectory_node parameters (ROS 2 parameter file). Units in the names' descriptions.
trajectory_node:
  ros__parameters:
    robot_config: ''                  # '' = the installed config/parabot.yaml
    rate_hz: 250.0                    # /parabot/reference stream, Hz (1000 works: see benchmarks/RESULTS.md)
    planned_trajectory_rate_hz: 50.0  # points of /parabot/planned_trajectory, Hz (pos/vel/acc/effort each)
    feedback_rate_hz: 10.0            # Move action feedback, Hz
    default_profile: quintic          # profile of a goal whose profile is '' (quintic | jerk_limited)
    start_lead_s: 0.02                # a new plan starts this long after it is planned, s
    busy_wait_s: 0.0001               # reference thread: busy-wait before each deadline, s
    gil_switch_interval_s: 0.0001     # sys.setswitchinterval of the node process, s
    realtime_priority: 20             # SCHED_FIFO priority of the reference thread (0 = normal scheduling)
    executor_priority: 10             # SCHED_FIFO priority of the executor threads (0 = normal; below realtime_priority)
