# player_node parameters (ROS 2 parameter file). Defaults shown. `make replay BAG=...` sets bag.
# A value outside its range is refused at start-up (one line naming it, exit status 2).
player_node:
  ros__parameters:
    bag: ''                # bag directory (metadata.yaml + .mcap) or a bare .mcap file
    rate: 1.0              # replay speed factor (2.0 = twice as fast), in [0.001, 1000]
    loop: false            # start again at the end
    topics: []             # only these topics (empty = every recorded topic)
    start_offset_s: 0.0    # skip this much bag time (s) from the start, in [0, 1e9]
    publish_clock: false   # publish the bag time on /clock (rosgraph_msgs/Clock)
    clock_rate_hz: 100.0   # /clock rate (Hz, wall time) when publish_clock is true, [0.1, 10000]
    start_delay_s: 1.0     # wait (s, [0, 3600]) after creating the publishers, for subscribers
    qos_depth: 100         # smallest keep_last depth of the replay publishers, [1, 100000]
    wait_for_subscribers: 0 # before playing, wait for this many subscribers per topic, [0, 1000]
    ack_timeout_s: 2.0     # at the end, wait (s, [0, 3600]) for reliable subscribers' acks
    exit_when_done: true   # exit once the bag has played (with loop: if a pass fails or plays nothing)
