# One joint's tolerance (the fields of control_msgs/JointTolerance; parabot has no control_msgs).
# 0 = not checked; a negative value is refused (INVALID_GOAL).
string name            # joint1, joint2, joint5 or joint4
float64 position       # rad
float64 velocity       # rad/s
float64 acceleration   # rad/s^2
