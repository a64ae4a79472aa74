# trajectory_node parameters (ROS 2 parameter file). Units in the names' descriptions.
trajectory_node:
  ros__parameters:
    robot_config: ''                  # '' = the installed config/parabot.yaml
    rate_hz: 250.0                    # /parabot/reference stream, Hz (1000 works: see benchmarks/RESULTS.md)
    planned_trajectory_rate_hz: 50.0  # points of /parabot/planned_trajectory, Hz (pos/vel/acc/effort each)
    planned_trajectory_max_points: 150  # most points per plan message (~6 us of GIL each: fits a 1 ms period; longer plans at a lower rate)
    feedback_rate_hz: 10.0            # Move action feedback, Hz
    default_profile: quintic          # profile of a goal whose profile is '' (quintic | jerk_limited | time_optimal)
    torque_policy: slow_down          # a plan asking a motor for more than peak_torque_nm x torque_margin: slow_down (re-timed to fit) | reject | ignore
    start_lead_s: 0.02                # a new plan starts this long after it is planned, s
    max_duration_s: 3600.0            # longest move a goal may ask or produce, s (ruckig computes <= 7600 s)
    max_pending_goals: 8              # goals waiting to be planned; one more is REJECTED 'busy: 8 goals pending'
    action_queue_depth: 100           # depth of the Move action's goal/cancel/result request queues
    busy_wait_s: 0.0001               # reference thread: busy-wait before each deadline, s
    gil_switch_interval_s: 0.0001     # sys.setswitchinterval of the node process, s
    realtime_priority: 20             # SCHED_FIFO priority of the reference thread (0 = normal scheduling)
    executor_priority: 10             # SCHED_FIFO priority of the executor threads (0 = normal; below realtime_priority)
    max_cartesian_speed_m_s: 0.5      # LIN / CIRC: tool-point speed limit at speed scale 1, m/s (x speed_scale)
    max_cartesian_accel_m_s2: 2.5     # LIN / CIRC: tool-point acceleration limit at speed scale 1, m/s^2 (x speed_scale^2)
    cartesian_orientation_tolerance_rad: 1.0e-5  # LIN / CIRC: largest distance of a waypoint orientation to the closest reachable one
    cartesian_solution_rate_hz: 100.0 # compute_cartesian_path: point rate of the solution, Hz
