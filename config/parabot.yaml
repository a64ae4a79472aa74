# parabot — the robot as data (thesis 2003, Table 2.1 and §1.4, §4.5–4.6).
# SI units and radians everywhere; degrees and millimetres only in these comments.
# Every module (kinematics, dynamics, URDF, sizing) reads this one file: nothing is defined twice.
#
# Angle conventions (Khalil–Kleinfinger modified DH, thesis eq. 2.3):
#   ^{j-1}T_j = Rot(x, alpha_j) Trans(x, d_j) Rot(z, theta_j + theta_offset_j) Trans(z, r_j)
# All arm joints 2, 3, 5, 6, 7 turn about parallel horizontal axes, so the arm plane angles add up:
#   upper arm (body 2) direction  = theta2           (in the arm plane, measured from x1, positive DOWN)
#   forearm   (body 3) direction  = theta5 + pi      (the parallelogram keeps body 3 parallel to body 5)
# Home (upper arm vertical, forearm horizontal): theta2 = -90 deg, theta5 = -180 deg.

name: parabot

# Lengths, metres (thesis §4.5: L3 = d2, L1 = d3, L2 = d4).
lengths_m:
  d2: 0.4    # upper arm (body 2) and coupler (body 6)
  d3: 0.2    # crank (body 5) and rear span of the forearm (body 3)
  d4: 0.4    # front span of the forearm (body 3), elbow O3 to wrist O4

# Khalil–Kleinfinger table (thesis Table 2.1). d and r are metres or the name of a length above.
# antecedent 0 is the base. joint7 is the cut joint of the parallelogram loop (see `loop`).
mdh:
  - {joint: joint1, antecedent: 0, motorized: true,  alpha: 0.0,                 d: 0.0, theta_offset: 0.0, r: 0.0}
  - {joint: joint2, antecedent: 1, motorized: true,  alpha: -1.5707963267948966, d: 0.0, theta_offset: 0.0, r: 0.0}
  - {joint: joint3, antecedent: 2, motorized: false, alpha: 0.0,                 d: d2,  theta_offset: 0.0, r: 0.0}
  - {joint: joint4, antecedent: 3, motorized: true,  alpha: -1.5707963267948966, d: 0.0, theta_offset: 0.0, r: d4}
  - {joint: joint5, antecedent: 1, motorized: true,  alpha: -1.5707963267948966, d: 0.0, theta_offset: 0.0, r: 0.0}
  - {joint: joint6, antecedent: 5, motorized: false, alpha: 0.0,                 d: d3,  theta_offset: 0.0, r: 0.0}
  - {joint: joint7, antecedent: 6, motorized: false, alpha: 0.0,                 d: d2,  theta_offset: 0.0, r: 0.0}

# The loop is cut at joint7: frame 7 is fixed to body 3 by a constant transform 7T3, itself
# written as one MDH row (thesis 2.6 prints 7T3 with theta3 and -d3: corrected, see
# docs/seed-errata.md). Frame 7 sits at the rear end of body 3, x7 pointing along body 3
# towards the elbow O3.
loop:
  cut_joint: joint7
  closes_on_body: 3
  T_7_3: {alpha: 0.0, d: d3, theta: -1.5707963267948966, r: 0.0}

# Motor-joint limits (order of the motor vector q: joint1, joint2, joint5, joint4).
# Position ranges are chosen for this arm (the thesis gives none); velocity, acceleration and
# jerk are ASSUMED from the GM9236 no-load speed (about 85 rpm = 8.9 rad/s at the output at
# 24 V, ratio 65.5) derated to a third for load and safety.
limits:
  joint1: {position: [-2.9670597283903604, 2.9670597283903604], velocity: 3.0, acceleration: 6.0, jerk: 40.0}   # +-170 deg base yaw
  joint2: {position: [-2.792526803190927, -0.3490658503988659], velocity: 2.0, acceleration: 5.0, jerk: 30.0}   # -160..-20 deg: upper arm +-70 deg about vertical
  joint5: {position: [-4.363323129985824, -2.0943951023931957], velocity: 2.0, acceleration: 5.0, jerk: 30.0}   # -250..-120 deg: forearm 70 deg below to 60 deg above horizontal
  joint4: {position: [-4.71238898038469, 4.71238898038469], velocity: 4.0, acceleration: 10.0, jerk: 80.0}      # +-270 deg wrist roll

# The parallelogram angle psi = theta6 = theta2 - theta5 (angle of the loop at O2, between the
# crank body 5 and the upper arm body 2). The loop flattens at psi = 0 or 180 deg, which is also
# the elbow singularity (upper arm and forearm aligned). Margin 20 deg each side:
#  - the coupler (body 6) force grows like 1/sin(psi): 1/sin(20 deg) = 2.9 times its value
#    with the loop square, a bound the bearings and body 6 are sized for (docs/sizing);
#  - it keeps a mechanical stop 20 deg before the dead point against any joint play;
#  - the elbow part of the Jacobian determinant, d2 d4 |sin(psi)|, stays >= 0.34 d2 d4.
parallelogram:
  min_angle: 0.3490658503988659   # 20 deg
  max_angle: 2.792526803190927    # 160 deg

# Named configurations, motor order joint1, joint2, joint5, joint4.
configurations:
  home: [0.0, -1.5707963267948966, -3.141592653589793, 0.0]   # upper arm vertical, forearm horizontal

# Tool frame relative to frame 4 (wrist flange). The translation must lie on the roll axis z4
# (x = y = 0): a 4-DOF arm positions such a tool point independently of the roll.
tool:
  xyz: [0.0, 0.0, 0.0]
  rpy: [0.0, 0.0, 0.0]

# Gravity in the base frame (z0 up), m/s^2.
gravity: [0.0, 0.0, -9.81]
