"""ament_flake8's rules (ROS 2 Jazzy ament_lint, configured in .flake8) over all our Python."""

from pathlib import Path
import subprocess
import sys

ROOT = Path(__file__).resolve().parents[1]
PATHS = ['ros_ws/src/parabot_model', 'ros_ws/src/parabot_control', 'tests', 'benchmarks']


def test_flake8_ament_rules():
    r = subprocess.run([sys.executable, '-m', 'flake8', *PATHS], cwd=ROOT,
                       capture_output=True, text=True)
    assert r.returncode == 0, f'flake8 found problems:\n{r.stdout}{r.stderr}'
