# viz_node parameters (ROS 2 parameter file). Defaults shown.
viz_node:
  ros__parameters:
    robot_config: ''          # '' = the installed share/parabot_model/config/parabot.yaml
    host: 127.0.0.1           # this machine only; 0.0.0.0 serves the (unauthenticated) view to the network
    port: 8765                # Foxglove WebSocket port (0 = any free port, logged)
    rate_hz: 60.0             # view rate (50..1000 Hz): the frames of the bodies
    plot_rate_hz: 50.0        # torques, singularity margin, tracking error (1..1000 Hz)
    scene_rate_hz: 10.0       # geometry, planned tool path and trail
    trail_length: 600         # tool positions in the trail (one per view tick: 10 s at 60 Hz)
    message_backlog: 256      # messages buffered per client (oldest dropped for a slow client)
    realtime_priority: 0      # SCHED_FIFO of the spinning and server threads (0 = normal scheduling)
