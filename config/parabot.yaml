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

# Lengths, metres (thesis §4.5: L3 = d2, L1 = d3, L2 = d4), each in (0, 1000] m. This is the one
# owner of each length: the MDH table names it (d: d2) or holds the same number; a number that
# disagrees is refused at load, naming both keys.
lengths_m:
  d2: 0.4    # upper arm (body 2) and coupler (body 6)
  d3: 0.2    # crank (body 5) and rear span of the forearm (body 3)
  d4: 0.4    # front span of the forearm (body 3), elbow O3 to wrist O4

# Khalil–Kleinfinger table (thesis Table 2.1). d and r are metres or the name of a length above
# (joint3.d = joint7.d = d2, joint6.d = d3, joint4.r = d4 must be those lengths); angles in rad.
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
# Ranges accepted at load (parabot_model/description.py): |position| <= 1e6 rad with
# upper - lower <= 4 pi (two turns); velocity, acceleration, jerk in (0, 1e6].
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

# Torque margin, in (0, 1]: a plan may ask each motor for at most design.drives.<joint>.
# peak_torque_nm x torque_margin (checked along every plan, parabot_model/torque_check.py). The
# rest of the peak is the feedback's: the drives' PD corrects the tracking error on top of the
# feedforward, and the model is not the arm (friction and rotor inertia are ASSUMED below, the
# payload may be off). 0.9 leaves 0.9 N.m of the 9 N.m: at the simulated drives' gains (Kp 400
# N.m/rad, Kd 16 N.m.s/rad) that is 2.2 mrad or 56 mrad/s of tracking error, and 6 times the
# Coulomb friction, the least certain term; the closed-loop benchmark (benchmarks/RESULTS.md)
# measures the feedback torque actually used.
torque_margin: 0.9

# Inverse kinematics (parabot_model.ik). A 4-DOF arm reaches a position and one roll: robot.ik
# answers orientation_unreachable when the closest reachable orientation is farther than this
# (rad) from the requested one, as ik_node does (its orientation_tolerance_rad); pass
# orientation_tolerance=ik.LOOSE to take the closest orientation whatever its residual.
ik:
  orientation_tolerance_rad: 1.0e-5

# Design data (owned by parabot_model.inertia; read by the dynamics and the sizing).
# Thesis §1.4 (material, motors), §4.5–4.6 (tube sections, masses), §4.7.3 (motor peak torque).
# Each body is a list of parts in its own MDH frame j (Khalil standard parameters are taken about
# O_j in frame j). Lengths: metres, or the name of a length in lengths_m ('d2', '-d3', ...), so
# changing a length changes the masses. Run `python -m parabot_model.inertia` for the table.
design:
  material:                      # thesis Table 1.1 and §4.6: aluminium alloy EN AW-Al MgSi T6
    name: EN AW-Al MgSi T6
    density_kg_m3: 2700.0        # thesis Table 1.1 / §4.6
    youngs_modulus_pa: 7.0e+10   # thesis Table 1.1 / §4.6 (70 GPa)
    yield_strength_pa: 2.5e+8    # thesis §4.6 (sigma_e = 250 MPa)
  bodies:
    body1:                       # turntable: carries the two shoulder motor-gearboxes
      parts:
        # PITTMAN GM9236 0.6 kg each (thesis §1.4.2), on the shoulder axis y1 (= z2 = z5) one
        # each side of the arm plane; the 0.07 m offset is ASSUMED (beside the 74 mm tube).
        # The turntable structure itself is not sized in the thesis: massless (ASSUMED).
        - {name: motor_joint2, shape: point_mass, mass_kg: 0.6, position_m: [0.0, 0.07, 0.0]}
        - {name: motor_joint5, shape: point_mass, mass_kg: 0.6, position_m: [0.0, -0.07, 0.0]}
    body2:                       # upper arm, O2 -> O3 along x2 (thesis §4.5 body 2: square tube)
      parts:
        - {name: upper_arm_tube, shape: square_tube, outer_m: 0.074, inner_m: 0.070,
           axis: x, from_m: 0.0, to_m: d2}
    body3:                       # forearm: rear end O7 (y3 = -d3) -> elbow O3 -> wrist O4 (y3 = d4)
      parts:
        - {name: forearm_tube, shape: hollow_cylinder, outer_m: 0.064, inner_m: 0.060,
           axis: y, from_m: -d3, to_m: d4}
        # wrist motor PITTMAN GM9236, 0.6 kg (thesis §1.4.2), lumped at the forearm end O4
        - {name: wrist_motor, shape: point_mass, mass_kg: 0.6, position_m: [0.0, d4, 0.0]}
    body4:                       # wrist flange + tool: the 1 kg payload (thesis §4.5) at the tool point
      parts:
        - {name: payload, shape: point_mass, mass_kg: 1.0, position_m: tool}
    body5:                       # crank, O5 = O2 -> O6 along x5 (thesis §4.5 body 5: square tube)
      parts:
        - {name: crank_tube, shape: square_tube, outer_m: 0.014, inner_m: 0.010,
           axis: x, from_m: 0.0, to_m: d3}
    body6:                       # coupler, O6 -> O7 along x6 (thesis §4.5 body 6: square tube)
      parts:
        - {name: coupler_tube, shape: square_tube, outer_m: 0.026, inner_m: 0.020,
           axis: x, from_m: 0.0, to_m: d2}
  # Identified or measured standard parameters override the derived ones, body by body, e.g.
  #   body3: {mass_kg: 1.3, first_moment_kg_m: [0.0, 0.3, 0.0],
  #           inertia_kg_m2: [XX, XY, XZ, YY, YZ, ZZ]}     # about O3, frame 3
  standard_parameters: {}
  # Drives, at the joint (output) side. Reflected rotor inertia = rotor_inertia * gear_ratio^2.
  #  gear_ratio 65.5: thesis §1.4.2 (GM9236).
  #  rotor_inertia_kg_m2 7.1e-6: ASSUMED (order of magnitude of a 52 mm brushed DC motor
  #    armature; the thesis's catalog [25] values are not reproduced in the text).
  #  coulomb_friction_nm 0.15, viscous_friction_nm_s_rad 0.05: ASSUMED (spur gearbox losses at
  #    the output, a few % of the 9 N.m peak; to be identified on the real arm).
  #  peak_torque_nm 9.0: thesis §4.7.3 ("valeur maximum que donne notre moteur, 9 N.m").
  #  torque_rate_limit_nm_s 500: ASSUMED from the drive's current loop (no data sheet at
  #    hand): a first-order loop of 500 Hz bandwidth (time constant 1 / (2 pi 500) = 0.32 ms)
  #    follows a torque ramp of rate R with a lag of R x 0.32 ms; R = 500 N.m/s keeps that lag
  #    at 0.16 N.m (1.8 % of the peak, the Coulomb friction's size) and asks at most 0.5 N.m
  #    per 1 ms control period. Bounds the jerk of the time-optimal profile (time_optimal.py).
  drives:
    joint1: {gear_ratio: 65.5, rotor_inertia_kg_m2: 7.1e-6, coulomb_friction_nm: 0.15,
             viscous_friction_nm_s_rad: 0.05, peak_torque_nm: 9.0, torque_rate_limit_nm_s: 500.0}
    joint2: {gear_ratio: 65.5, rotor_inertia_kg_m2: 7.1e-6, coulomb_friction_nm: 0.15,
             viscous_friction_nm_s_rad: 0.05, peak_torque_nm: 9.0, torque_rate_limit_nm_s: 500.0}
    joint5: {gear_ratio: 65.5, rotor_inertia_kg_m2: 7.1e-6, coulomb_friction_nm: 0.15,
             viscous_friction_nm_s_rad: 0.05, peak_torque_nm: 9.0, torque_rate_limit_nm_s: 500.0}
    joint4: {gear_ratio: 65.5, rotor_inertia_kg_m2: 7.1e-6, coulomb_friction_nm: 0.15,
             viscous_friction_nm_s_rad: 0.05, peak_torque_nm: 9.0, torque_rate_limit_nm_s: 500.0}

# Sizing (owned by parabot_model.sizing; thesis chapter 4). Material, tube sections, motors and
# payload are read from `design:` above; only the sizing's own choices live here.
# `python -m parabot_model.sizing --out docs/sizing` writes the report.
sizing:
  safety_factor: 2.0   # thesis §4.5 (Fs = 2): sigma <= sigma_e/Fs, tau <= sigma_e/(sqrt(3) Fs)
  # Static load case (thesis §4.5): own weights of the tubes + the payload of design.bodies.body4
  # at the tool point; `include_wrist_motor` adds the point masses of design.bodies.body3 (the
  # thesis leaves the wrist motor out). Worst static poses: an n x n grid of the joint2/joint5
  # limits kept inside the parallelogram range.
  load_case:
    include_wrist_motor: true
    pose_grid: 9
  # Euler buckling effective-length factors (buckling.py): body 2 clamped at O2 by its locked
  # motor, top end free to sway with the parallelogram -> 2; body 6 pinned-pinned -> 1;
  # body 5 (crank, compressed in some poses) clamped at the motor shaft, tip free -> 2.
  buckling_k_factor: {body2: 2.0, body5: 2.0, body6: 1.0}
  # Static tool-point deflection allowed under the load case, worst pose. ASSUMED (the thesis
  # states no precision requirement): 0.5 mm.
  deflection_limit_m: 0.0005
  # Motor check against the PITTMAN GM9236 (thesis §1.4.2, ratio 65.5 and 9 N.m peak from
  # design.drives). Continuous output torque: ASSUMED = motor continuous torque x ratio x gear
  # efficiency, with the motor continuous torque of the Ametek Pittman 9233S013 data sheet
  # (Tc = 4.7 oz-in = 0.033 N.m; stall 0.22 N.m), the shorter sibling of the 9236 in the same
  # 9230 frame, taken as a conservative stand-in because no 9236 sheet is at hand; gear
  # efficiency 0.73 ASSUMED for a multi-stage spur gearbox. 0.033 * 65.5 * 0.73 = 1.58 N.m.
  # (Cross-check: stall 0.22 * 65.5 * 0.73 = 10.5 N.m, the order of the thesis's 9 N.m peak.)
  motor:
    name: PITTMAN GM9236 (65.5:1)
    motor_continuous_torque_nm: 0.033
    gear_efficiency: 0.73
    source: >-
      ASSUMED: continuous torque of the Ametek Pittman 9233S013 data sheet (0.033 N.m, 9230
      frame) as a conservative stand-in for the 9236; efficiency 0.73 assumed
  # Materials the optimiser may choose (thesis Table 1.1: density and Young's modulus as
  # printed; its rho/E column is rho / E in kg m^-3 GPa^-1, printed "m^2/s^2"). The table has no
  # yield strengths: each yield_strength_pa is the minimum 0.2 % proof stress of the named
  # standard's temper (handbook value, from the standards' tables as recalled here: to be
  # checked against the documents before a real design), except the alloy of design.material,
  # whose 250 MPa is the thesis's own (§4.6). The first entry must be design.material.
  materials:
    - {name: EN AW-Al MgSi T6, density_kg_m3: 2700.0, youngs_modulus_pa: 7.0e+10,
       yield_strength_pa: 2.5e+8, source: "thesis Table 1.1 (rho, E), §4.6 (sigma_e)"}
    - {name: EN AW-Al 99.5 O, density_kg_m3: 2700.0, youngs_modulus_pa: 6.9e+10,
       yield_strength_pa: 2.0e+7, source: "Table 1.1; yield: EN 485-2, EN AW-1050A O, Rp0.2 >= 20 MPa"}
    - {name: X20Cr13, density_kg_m3: 7900.0, youngs_modulus_pa: 2.0e+11,
       yield_strength_pa: 5.0e+8, source: "Table 1.1; yield: EN 10088-3, 1.4021 +QT700, Rp0.2 >= 500 MPa"}
    - {name: annealed copper, density_kg_m3: 8900.0, youngs_modulus_pa: 1.2e+11,
       yield_strength_pa: 6.9e+7, source: "Table 1.1; yield: ASM Handbook vol. 2, C11000 annealed O60, 69 MPa"}
    - {name: CuZn38Pb2 half-hard, density_kg_m3: 8500.0, youngs_modulus_pa: 8.0e+10,
       yield_strength_pa: 2.5e+8, source: "Table 1.1; yield: EN 12164, CW608N R430, Rp0.2 >= 250 MPa"}
    - {name: G-CuSn10, density_kg_m3: 8800.0, youngs_modulus_pa: 9.0e+10,
       yield_strength_pa: 1.3e+8, source: "Table 1.1; yield: EN 1982, CC480K-GS, Rp0.2 >= 130 MPa"}
    - {name: rolled zinc, density_kg_m3: 7100.0, youngs_modulus_pa: 8.5e+10,
       yield_strength_pa: 1.0e+8, source: "Table 1.1; yield: EN 988 (Zn-Cu-Ti sheet), Rp0.2 >= 100 MPa"}
  # Drive-train sizing (drive.py, thesis §4.7.3 "size the reducers"). The motor's own line at
  # the supply voltage: stall torque and no-load speed at the motor shaft. The thesis gives the
  # GM9236's ratio (65.5, design.drives) and its output peak (9 N.m, design.drives), no motor
  # data: the motor stall torque is taken as that peak / (65.5 x sizing.motor.gear_efficiency)
  # = 0.188 N.m (ASSUMED: the thesis's 9 N.m read as the stall torque at the supply voltage);
  # the no-load speed is ASSUMED from the limits' comment above (85 rpm at the output at 24 V,
  # 65.5:1: 5567 rpm = 583 rad/s at the motor). Output for a ratio N and efficiency eta: stall
  # eta N Tm, no-load speed w0 / N; the joint velocity limits of `limits:` scale with 65.5 / N
  # (a fixed share of the no-load speed). Catalogue ratios of the GM9000 gearbox family:
  # ASSUMED (the Pittman catalogue [25] is not in the thesis text; standard GM9000 ratios as
  # recalled, 65.5 among them).
  drive_train:
    supply_voltage_v: 24.0
    motor_no_load_speed_rad_s: 583.0
    catalogue_ratios: [5.9, 11.5, 19.7, 38.3, 65.5, 127.8, 218.4, 425.9, 728.1]
    # the demo's pick-and-place cycle (parabot_control/demo.py POSES and CYCLE): tool
    # positions (m, base_link) and wrist roll (rad), from home and back to home
    demo_cycle:
      - {name: above_pick, xyz: [0.35, -0.30, 0.30], roll: 0.0}
      - {name: pick, xyz: [0.35, -0.30, 0.12], roll: 0.0}
      - {name: above_pick, xyz: [0.35, -0.30, 0.30], roll: 0.0}
      - {name: above_place, xyz: [0.35, 0.30, 0.30], roll: 1.5707963267948966}
      - {name: place, xyz: [0.35, 0.30, 0.12], roll: 1.5707963267948966}
      - {name: above_place, xyz: [0.35, 0.30, 0.30], roll: 1.5707963267948966}
  # Demanding trajectories (dynamic loads and motor check): synchronised quintic moves (thesis
  # 4.45) between the vertices of the joint2/joint5 region (limits x parallelogram range), the
  # duration set so that the governing joint reaches its velocity or acceleration limit
  # (limits: in this file); each move once with joint1 and joint4 still and once sweeping their
  # whole range at the same time.
  trajectories:
    samples_per_move: 81
  # Design optimisation (optimise.py): minimise the moving tube mass over standard tube sizes
  # and the lengths, under stress (static + dynamic), buckling, deflection and peak motor torque
  # constraints. Tube catalogue: common EN 755 aluminium extrusion sizes (outer m x wall m).
  # Lengths on a grid [min, max, step]; the reach d2 + d4 is kept >= min_reach_m (the thesis
  # design's reach) so the workspace does not shrink.
  optimisation:
    tubes:
      body2:
        kind: square
        outer_m: [0.015, 0.02, 0.025, 0.03, 0.035, 0.04, 0.05, 0.06, 0.07, 0.08]
        wall_m: [0.001, 0.0015, 0.002, 0.003, 0.004]
      body3:
        kind: round
        outer_m: [0.016, 0.02, 0.025, 0.03, 0.035, 0.04, 0.045, 0.05, 0.06, 0.07, 0.08]
        wall_m: [0.001, 0.0015, 0.002, 0.003, 0.004]
      body5:
        kind: square
        outer_m: [0.01, 0.012, 0.015, 0.02, 0.025, 0.03, 0.035, 0.04, 0.05, 0.06]
        wall_m: [0.001, 0.0015, 0.002, 0.003, 0.004]
      body6:
        kind: square
        outer_m: [0.01, 0.012, 0.015, 0.02, 0.025, 0.03, 0.035, 0.04, 0.05]
        wall_m: [0.001, 0.0015, 0.002, 0.003, 0.004]
    lengths_m:
      d2: [0.3, 0.5, 0.025]
      d3: [0.1, 0.3, 0.025]
      d4: [0.3, 0.5, 0.025]
    min_reach_m: 0.8
    max_evaluations: 2000         # per run (two runs: without and with the motor constraint); an
    #   upper bound: with this catalogue both runs converge (586 and 1602 evaluations, 14.7 min
    #   for the whole report on 2 cores, 2026-12-15); 250 stopped both runs early
