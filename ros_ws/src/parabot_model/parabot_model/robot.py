"""The facade: ``load_robot(path) -> Robot`` with fk / ik / jacobian / motor_torques / ..."""

from os import PathLike
from typing import Optional, Tuple, Union

import numpy as np
from numpy.typing import ArrayLike

from . import differential, limits, motion
from .description import default_config_path, load_description, MOTOR_JOINTS, \
    RobotDescription
from .dynamics import Dynamics, JointReactions
from .geometry import FloatOrArray, Frames, Geometry
from .ik import BatchIkResult, IkResult, IkSolver
from .inertia import InertialModel, parse_design


class Robot:
    """A loaded robot: the fixed model behind the public API (see README)."""

    motor_joints = MOTOR_JOINTS

    def __init__(self, desc: RobotDescription) -> None:
        self.description = desc
        self.geometry = Geometry(desc)

    @property
    def home(self) -> Tuple[float, ...]:
        return self.description.home

    def passive(self, q: ArrayLike) -> Tuple[FloatOrArray, FloatOrArray, FloatOrArray]:
        """(theta3, theta6, theta7) of the passive joints from the motor angles."""
        return self.geometry.passive(q)

    def joint_angles(self, q: ArrayLike) -> np.ndarray:
        """theta1..theta7 from the motor angles."""
        return self.geometry.joint_angles(q)

    def fk(self, q: ArrayLike) -> np.ndarray:
        """4x4 tool pose in base_link for motor angles q (joint1, joint2, joint5, joint4)."""
        return self.geometry.fk(q)

    def frames(self, q: ArrayLike) -> Frames:
        return self.geometry.frames(q)

    # --- kinematics: ik.py, differential.py (inverse model, Jacobian, singularities) ---
    @property
    def ik_solver(self) -> IkSolver:
        """Return the analytic inverse geometric model (ik.IkSolver), built on first use."""
        solver = self.__dict__.get('_ik_solver')
        if solver is None:
            solver = IkSolver(self.geometry, self.description)
            self.__dict__['_ik_solver'] = solver
        return solver

    def ik(self, T: ArrayLike, seed: Optional[ArrayLike] = None, position_only: bool = False,
           orientation_tolerance: Optional[float] = None) -> Union[IkResult, BatchIkResult]:
        """
        Inverse geometric model, all branches.

        T: 4x4 tool pose in base_link (or a (3,) position with position_only) -> ik.IkResult
        (.success, .reason, .solutions best first = nearest `seed` (default home), .position_error,
        .orientation_error, .branches, .singularity_measure). T (N, 4, 4) -> ik.BatchIkResult (best
        solution per pose). Without position_only the orientation is the closest reachable one and
        its residual is reported; a residual above orientation_tolerance (rad; None = the
        description's ik.orientation_tolerance_rad, 1e-5 in config/parabot.yaml) is a failure,
        reason 'orientation_unreachable', with the closest solutions still listed;
        orientation_tolerance=ik.LOOSE (inf) takes the closest orientation as a success.
        """
        return self.ik_solver.ik(T, seed, position_only, orientation_tolerance)

    def jacobian(self, q: ArrayLike, frame: str = 'base') -> np.ndarray:
        """
        Return the 6x4 Jacobian [v; w] of the tool point in motor coordinates.

        Projected on 'base' (base_link) or 'frame2'; (N, 4) -> (N, 6, 4).
        """
        return differential.jacobian(self.geometry, q, frame)

    def ik_velocity(self, q: ArrayLike, twist: ArrayLike,
                    damping: Optional[Union[float, str]] = None,
                    frame: str = 'base') -> np.ndarray:
        """
        Return the motor velocities for a tool twist [v; w] (6,) or a linear velocity (3,).

        Pseudo-inverse, or damped least squares with `damping` (lambda), or damping='auto':
        the pseudo-inverse away from singularities, damped near them (differential.py,
        AUTO_DAMPING_SIGMA for the rule).
        """
        return differential.ik_velocity(self.geometry, q, twist, damping, frame)

    def singularity_measure(self, q: ArrayLike) -> FloatOrArray:
        """|det J_position| / (d2 L (d2 + L)) in [0, 1): 0 on a singularity."""
        return differential.singularity_measure(self.geometry, q)

    def check_limits(self, q: ArrayLike) -> limits.LimitCheck:
        """
        limits.LimitCheck (reason, message) for motor angles q (4,).

        ('', '') within the joint limits and the parallelogram range, else
        limits.REASON_JOINT_LIMITS, REASON_PARALLELOGRAM or REASON_INVALID_INPUT (NaN) and a
        message naming the joint and the value (limits.check_limits).
        """
        return limits.check_limits(self.description, q)

    def within_limits(self, q: ArrayLike) -> Union[bool, np.ndarray]:
        """Return True when q (4,) is within limits; (N, 4) -> (N,) bool array."""
        return limits.within_limits(self.description, q)

    # --- dynamics: dynamics.py (inverse/forward dynamics, mass matrix, reactions) ---
    @property
    def dynamics(self) -> Dynamics:
        """Return the dynamic model (built on first use from the ``design:`` section)."""
        dyn = self.__dict__.get('_dynamics')
        if dyn is None:
            dyn = Dynamics(self.description, self.geometry, parse_design(self.description))
            self.__dict__['_dynamics'] = dyn
            # hot path (1 kHz feedforward): the instance attribute shadows the delegating
            # method below, same signature and result, one Python call less
            self.__dict__['motor_torques'] = dyn.motor_torques
        return dyn

    @property
    def inertial_model(self) -> InertialModel:
        """
        Return the standard parameters per body, drives and material.

        An inertia.InertialModel.
        """
        return self.dynamics.model

    def motor_torques(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike,
                      wrench: Optional[ArrayLike] = None,
                      include_friction: bool = True) -> np.ndarray:
        """
        Return the motor torques (N.m) in `motor_joints` order for (4,) or (N, 4) states.

        Including rotor inertia and friction. `wrench` (6,) or (N, 6): [fx, fy, fz, mx, my, mz]
        the tool exerts on the environment, base frame, moment about the tool point.
        """
        return self.dynamics.motor_torques(q, qd, qdd, wrench=wrench,
                                           include_friction=include_friction)

    def mass_matrix(self, q: ArrayLike) -> np.ndarray:
        """Closed-loop inertia matrix A(q) (4x4 or Nx4x4) in motor coordinates."""
        return self.dynamics.mass_matrix(q)

    def bias_torques(self, q: ArrayLike, qd: ArrayLike,
                     wrench: Optional[ArrayLike] = None) -> np.ndarray:
        """h(q, qd): Coriolis, centrifugal, gravity (+ wrench) motor torques, no friction."""
        return self.dynamics.bias_torques(q, qd, wrench)

    def forward_dynamics(self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike,
                         wrench: Optional[ArrayLike] = None,
                         include_friction: bool = True) -> np.ndarray:
        """Motor accelerations qdd = A^-1 (tau - h - friction), (4,) or (N, 4)."""
        return self.dynamics.forward_dynamics(q, qd, tau, wrench, include_friction)

    def joint_reactions(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike,
                        wrench: Optional[ArrayLike] = None) -> JointReactions:
        """Reaction force/moment on each body at each joint (dynamics.JointReactions)."""
        return self.dynamics.joint_reactions(q, qd, qdd, wrench)

    # --- motion: motion.py (kinematic profiles + the torque check, torque_check.py) ---
    def plan_move(self, start_state, target_q: ArrayLike, profile: str = 'jerk_limited',
                  speed_scale: float = 1.0, duration: float = 0.0,
                  torque_policy: str = 'slow_down', **options) -> motion.MoveResult:
        """
        Plan a move of the motor joints that the motors can follow.

        start_state: trajectory.MotionState (or motor angles at rest); target_q (4,) motor
        order; profile 'quintic', 'jerk_limited' or 'time_optimal'; duration 0 = shortest;
        torque_policy 'slow_down', 'reject' or 'ignore' (motion.py). Returns motion.MoveResult
        (.plan: sample it with trajectory.sample(plan, rate_hz); .reason, .message,
        .peak_motor_torques_nm, .slowed_by). options: max_duration_s, lowest_speed_scale,
        torque_margin, dt_s (motion.plan_move).
        """
        return motion.plan_move(self, start_state, target_q, profile, speed_scale, duration,
                                torque_policy, **options)

    def potential_energy(self, q: ArrayLike) -> FloatOrArray:
        return self.dynamics.potential_energy(q)

    def kinetic_energy(self, q: ArrayLike, qd: ArrayLike) -> FloatOrArray:
        return self.dynamics.kinetic_energy(q, qd)


def load_robot(path: Optional[Union[str, PathLike]] = None) -> Robot:
    """Load config/parabot.yaml (or `path`) and build the robot."""
    if path is None:
        path = default_config_path()
    return Robot(load_description(path))
