# Collision model of parabot (parabot_model/collision.py). The robot is capsules
# sized from design.bodies of parabot.yaml; the payload a sphere of
# payload_radius_m at the payload point mass; margin_m pads every distance.
# self_collision: written by `python -m parabot_model.collision --write`, which
# samples the joint-limit box (within the parallelogram range): a pair of capsules
# in contact in none of the samples (disabled_never) or in all of them
# (disabled_always, adjacent bodies) is not checked; the enabled pairs are.
collision:
  payload_radius_m: 0.04
  margin_m: 0.0
  self_collision:
    samples: 20000
    seed: 0
    enabled:
      - [coupler_tube, upper_arm_tube]
    disabled_never:
      - [forearm_tube, motor_joint2]
      - [motor_joint2, wrist_motor]
      - [coupler_tube, motor_joint2]
      - [motor_joint2, payload]
      - [forearm_tube, motor_joint5]
      - [motor_joint5, wrist_motor]
      - [coupler_tube, motor_joint5]
      - [motor_joint5, payload]
      - [upper_arm_tube, wrist_motor]
      - [payload, upper_arm_tube]
      - [crank_tube, forearm_tube]
      - [crank_tube, wrist_motor]
      - [coupler_tube, wrist_motor]
      - [crank_tube, payload]
      - [coupler_tube, payload]
    disabled_always:
      - [motor_joint2, motor_joint5]
      - [motor_joint2, upper_arm_tube]
      - [crank_tube, motor_joint2]
      - [motor_joint5, upper_arm_tube]
      - [crank_tube, motor_joint5]
      - [forearm_tube, upper_arm_tube]
      - [crank_tube, upper_arm_tube]
      - [forearm_tube, wrist_motor]
      - [coupler_tube, forearm_tube]
      - [forearm_tube, payload]
      - [payload, wrist_motor]
      - [coupler_tube, crank_tube]
