# One object of the planning scene, shaped after moveit_msgs/CollisionObject (one primitive).
uint8 ADD = 0
uint8 REMOVE = 1                         # by id; primitive and pose ignored
uint8 MOVE = 2                           # by id: the new pose; the primitive is kept
string id
uint8 operation
shape_msgs/SolidPrimitive primitive      # BOX [x, y, z], SPHERE [radius], CYLINDER [height, radius] (m)
geometry_msgs/Pose pose                  # in base_link; a cylinder's axis is the pose's z
