# recorder_node parameters (ROS 2 parameter file). Defaults shown, except
# realtime_priority: the node's built-in default is 0 (normal scheduling); this file raises it.
# A value outside its range is refused at start-up (one line naming it, exit status 2).
recorder_node:
  ros__parameters:
    topics:                       # absolute topic names; each is subscribed once a publisher
      - /joint_states             # is discovered, with a QoS matching the publishers' offers
      - /parabot/reference
      - /parabot/feedforward
      - /parabot/planned_trajectory
      - /diagnostics
    output_dir: ''                # '' = <repo>/bags (PARABOT_ROOT) or ./bags
    bag_name: ''                  # '' = parabot_<YYYYmmdd>_<HHMMSS>; must not exist yet
    qos_depth: 1000               # subscription queue depth per topic (messages), [1, 1e6]
    chunk_size_kib: 256           # MCAP chunk size (KiB, [1, 1048576]); SIGKILL loses <= 1 chunk
    flush_period_s: 1.0           # close the chunk and flush at least this often (s, [0.01, 3600])
    discovery_period_s: 0.2       # look for publishers of new topics this often (s, [0.01, 60])
    compression: zstd             # chunk compression: zstd, lz4 or none
    drain_timeout_s: 10.0         # on SIGINT/SIGTERM, write the backlog for at most this (s, [0, 600])
    realtime_priority: 5          # SCHED_FIFO priority of the recording thread, [0, 99] (0 = normal);
                                  # below robot_sim/dynamics (10) and trajectory_node (20)
