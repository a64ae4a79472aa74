"""parabot_model: geometry, kinematics, dynamics and sizing of the parabot arm (pure Python)."""

from .description import ConfigError, load_description, MOTOR_JOINTS  # noqa: F401
from .robot import load_robot, Robot  # noqa: F401
