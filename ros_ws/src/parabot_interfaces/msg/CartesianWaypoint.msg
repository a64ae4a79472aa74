# One segment of a Cartesian sequence (Move goal TARGET_SEQUENCE): where the tool goes and how.
uint8 PATH_LIN = 1
uint8 PATH_CIRC = 2
uint8 CIRC_VIA = 0
uint8 CIRC_CENTER = 1
geometry_msgs/Pose pose                  # tool0 at the segment's end, in the goal's waypoints_frame_id (base_link)
uint8 path_type                          # LIN (1: straight line) or CIRC (2: arc); PTP (0) is not part of a sequence
geometry_msgs/Point circ_point           # CIRC: a point the arc passes through (VIA) or its centre (CENTER), m
uint8 circ_point_type                    # CIRC_VIA (0) or CIRC_CENTER (1)
float64 blend_radius                     # m: the path is blended into the next segment inside this sphere about the pose (no stop); 0 = stop here
