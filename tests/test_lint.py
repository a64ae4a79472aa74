"""ROS 2 Jazzy ament_lint's Python rules over all our Python: ament_flake8 and ament_pep257."""

from pathlib import Path
import subprocess
import sys

ROOT = Path(__file__).resolve().parents[1]
PATHS = ['ros_ws/src/parabot_model', 'ros_ws/src/parabot_control', 'tests', 'benchmarks',
         'examples']
PEP257_PATHS = ['ros_ws/src', 'tests', 'benchmarks', 'scripts', 'examples']
PEP257_EXCLUDE = {'_dynamics_generated.py', 'build', 'install', 'log'}   # as .flake8's exclude


def test_flake8_ament_rules():
    r = subprocess.run([sys.executable, '-m', 'flake8', *PATHS], cwd=ROOT,
                       capture_output=True, text=True)
    assert r.returncode == 0, f'flake8 found problems:\n{r.stdout}{r.stderr}'


def test_pep257_ament_convention():
    """
    Check the docstrings with ament_pep257's "ament" convention (pydocstyle).

    The convention ignores D100-D107, D203, D212 and D404; the one generated module and any
    colcon build, install or log directory are left out. ament_pep257 prints a `checking` line
    per file on stdout and the errors on stderr: the failure message shows the errors.
    """
    excludes = sorted(str(p) for d in PEP257_PATHS for p in (ROOT / d).rglob('*')
                      if p.name in PEP257_EXCLUDE)
    r = subprocess.run([sys.executable, '-m', 'ament_pep257.main', *PEP257_PATHS,
                        '--exclude', *excludes], cwd=ROOT, capture_output=True, text=True)
    out = ''.join(line for line in r.stdout.splitlines(True) if not line.startswith('checking '))
    assert r.returncode == 0, f'ament_pep257 found problems:\n{out}{r.stderr}'
