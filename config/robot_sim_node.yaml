# robot_sim_node parameters (ROS 2 parameter file). Defaults shown (the simulator's own in
# parabot_model.simulation.SimulationParams), except realtime_priority: the node's built-in
# default is 0 (normal scheduling); this file raises it. A value outside its range stops the
# node with one line naming it (exit status 2).
robot_sim_node:
  ros__parameters:
    robot_config: ''              # '' = the installed share/parabot_model/config/parabot.yaml
    mode: kinematic               # kinematic (follow /parabot/reference) | dynamic
    rate_hz: 250.0                # /joint_states publish rate
    integration_dt_s: 0.001       # dynamic: fixed step [1e-5, 1e-3] s: torque held, RK4 over it
    # PD on the reference error, motor order joint1, joint2, joint5, joint4. With the
    # closed-loop inertias A = diag(0.33, 0.44, 0.32, 0.030) kg m^2 at home: about 35 rad/s
    # (joints 1, 2, 5) and 57 rad/s (wrist), damping ratio about 0.7; omega * dt << 2.
    # Each: 4 numbers in [0, 1e6] N.m/rad (Kp) and [0, 1e4] N.m.s/rad (Kd).
    kp_nm_rad: [400.0, 400.0, 400.0, 100.0]
    kd_nm_s_rad: [16.0, 16.0, 16.0, 2.5]
    wrist_feedforward: true       # joint4 feedforward computed here (not on /parabot/feedforward)
    feedforward_timeout_s: 0.1    # [0, 3600] s: an older /parabot/feedforward counts as none
    max_extrapolation_s: 0.02     # [0, 1] s: reference extrapolated from its stamp by at most this
    realtime_priority: 10         # [0, 99] SCHED_FIFO of the spinning thread (0 = normal)
    # The plant and the measurement (make identify): a robot YAML whose dynamics the dynamic mode
    # integrates ('' = robot_config; e.g. config/plant_example.yaml), and the standard
    # deviations of Gaussian noise on the published effort (N.m), positions (rad) and
    # velocities (rad/s), seeded by noise_seed. 0 = exact measurements.
    plant_config: ''
    effort_noise_nm: 0.0
    position_noise_rad: 0.0
    velocity_noise_rad_s: 0.0
    noise_seed: 0
    publish_every_period: false   # dynamic: a late tick publishes each period it integrates
