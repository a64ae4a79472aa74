"""
Check that parabot_model is pure Python: no ROS package imported at module level.

parabot_model is pure Python: importing any of its modules pulls in no ROS client library
(rclpy), no rosidl runtime and no message package. (Imports made inside functions at call
time are not covered; module-level imports are.)
"""

from pathlib import Path
import subprocess
import sys
import textwrap

PACKAGE_ROOT = Path(__file__).resolve().parents[1]

CHECK = textwrap.dedent('''
    import importlib
    import pkgutil
    import sys
    sys.path.insert(0, sys.argv[1])
    import parabot_model
    assert parabot_model.__file__.startswith(sys.argv[1]), parabot_model.__file__
    names = ['parabot_model'] + [m.name for m in pkgutil.walk_packages(
        parabot_model.__path__, 'parabot_model.')]
    for name in names:
        importlib.import_module(name)
    ros = sorted(m for m in sys.modules
                 if m == 'rclpy' or m.startswith('rclpy.') or m.startswith('rosidl')
                 or m.endswith('_msgs') or '_msgs.' in m)
    print(len(names), 'modules imported')
    if ros:
        sys.exit('ROS modules imported: ' + ', '.join(ros))
''')


def run_check(prelude=''):
    return subprocess.run([sys.executable, '-c', prelude + CHECK, str(PACKAGE_ROOT)],
                          capture_output=True, text=True, timeout=120)


def test_no_ros_module_imported():
    proc = run_check()
    assert proc.returncode == 0, proc.stderr
    # every module was found (the walk did not silently stop at the package)
    assert int(proc.stdout.split()[0]) >= 10, proc.stdout


def test_the_check_can_fail():
    # a ROS module in sys.modules (stand-ins, so this runs without ROS installed) is reported
    for name in ('rclpy', 'rosidl_runtime_py', 'parabot_msgs', 'std_msgs.msg'):
        proc = run_check(f'import sys, types\n'
                         f'sys.modules[{name!r}] = types.ModuleType({name!r})\n')
        assert proc.returncode == 1 and f'ROS modules imported: {name}' in proc.stderr, \
            (name, proc.stderr)
