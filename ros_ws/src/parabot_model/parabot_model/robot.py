"""The facade: ``load_robot(path) -> Robot`` with fk / ik / jacobian / motor_torques / ..."""

from pathlib import Path

from .description import load_description, MOTOR_JOINTS, RobotDescription
from .geometry import Geometry


class Robot:
    """A loaded robot: the fixed model behind the public API (see README)."""

    motor_joints = MOTOR_JOINTS

    def __init__(self, desc: RobotDescription):
        self.description = desc
        self.geometry = Geometry(desc)

    @property
    def home(self):
        return self.description.home

    def passive(self, q):
        """(theta3, theta6, theta7) of the passive joints from the motor angles."""
        return self.geometry.passive(q)

    def joint_angles(self, q):
        """theta1..theta7 from the motor angles."""
        return self.geometry.joint_angles(q)

    def fk(self, q):
        """4x4 tool pose in base_link for motor angles q (joint1, joint2, joint5, joint4)."""
        return self.geometry.fk(q)

    def frames(self, q):
        return self.geometry.frames(q)

    # --- kinematics: ik.py, differential.py (inverse model, Jacobian, singularities) ---

    # --- dynamics: dynamics.py (inverse/forward dynamics, mass matrix, reactions) ---


def load_robot(path=None) -> Robot:
    """Load config/parabot.yaml (or `path`) and build the robot."""
    if path is None:
        path = default_config_path()
    return Robot(load_description(path))


def default_config_path() -> Path:
    """The robot config: the installed share/parabot_model/config/parabot.yaml when the package
    is installed, else the repository's config/parabot.yaml."""
    here = Path(__file__).resolve()
    for parent in here.parents:
        for cand in (parent / 'share' / 'parabot_model' / 'config' / 'parabot.yaml',
                     parent / 'config' / 'parabot.yaml'):
            if cand.is_file():
                return cand
    raise FileNotFoundError('config/parabot.yaml not found; pass the path explicitly')
