"""Start and stop node processes by their own PID (SIGINT, then wait; never by name).

Used by the bring-up, the demo and the tests: the embedded stand-in for `ros2 launch`.
"""

import os
from pathlib import Path
import signal
import subprocess
import time

from ament_index_python.packages import get_package_prefix


def node_executable(node: str, package: str = 'parabot_control') -> str:
    """install/<pkg>/lib/<pkg>/<node>: what `ros2 run <pkg> <node>` execs."""
    exe = Path(get_package_prefix(package)) / 'lib' / package / node
    if not exe.is_file():
        raise FileNotFoundError(f'{package} has no executable {node!r} ({exe})')
    return str(exe)


def config_dir() -> Path:
    """The repository's config/ when running from a checkout, else the installed share dir."""
    root = os.environ.get('PARABOT_ROOT')
    if root and (Path(root) / 'config').is_dir():
        return Path(root) / 'config'
    from ament_index_python.packages import get_package_share_directory
    return Path(get_package_share_directory('parabot_control')) / 'config'


class NodeProcess:
    """One node in its own process; `stop()` sends SIGINT and waits, escalating only on
    timeout. Output goes to `log_path` (or is inherited)."""

    def __init__(self, node: str, params_file=None, ros_args=(), env=None, log_path=None,
                 package='parabot_control'):
        self.node = node
        cmd = [node_executable(node, package)]
        # The parameter file first: with ROS 2 arguments the last one wins, so explicit
        # `-p name:=value` overrides in ros_args beat the file.
        ros = ['--params-file', str(params_file)] if params_file is not None else []
        ros += list(ros_args)
        if ros:
            cmd += ['--ros-args'] + ros
        self.cmd = cmd
        self._log = open(log_path, 'wb') if log_path else None
        self.proc = subprocess.Popen(
            cmd, env=env, stdin=subprocess.DEVNULL,
            stdout=self._log if self._log else None,
            stderr=subprocess.STDOUT if self._log else None,
            start_new_session=True)  # Ctrl-C in a terminal reaches us, we forward it

    @property
    def pid(self) -> int:
        return self.proc.pid

    def running(self) -> bool:
        return self.proc.poll() is None

    def stop(self, timeout_s: float = 10.0) -> int:
        """SIGINT, wait; then SIGTERM, wait; then SIGKILL. Returns the exit code."""
        try:
            for sig, wait_s in ((signal.SIGINT, timeout_s), (signal.SIGTERM, 3.0),
                                (signal.SIGKILL, 3.0)):
                if self.proc.poll() is not None:
                    break
                self.proc.send_signal(sig)
                try:
                    self.proc.wait(wait_s)
                except subprocess.TimeoutExpired:
                    continue
            return self.proc.wait(1.0)
        finally:
            if self._log:
                self._log.close()
                self._log = None


def stop_all(processes, timeout_s: float = 10.0):
    """Stop in reverse start order; returns {node: exit code}."""
    codes = {}
    for p in reversed(list(processes)):
        codes[p.node] = p.stop(timeout_s)
    return codes


def wait_until(predicate, timeout_s: float, period_s: float = 0.05) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(period_s)
    return bool(predicate())
