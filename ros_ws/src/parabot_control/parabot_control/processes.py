"""
Start and stop node processes by their own PID (SIGINT, then wait; never by name).

Used by the bring-up, the demo and the tests: the embedded stand-in for `ros2 launch`.
"""

import fcntl
import os
from pathlib import Path
import signal
import subprocess
import tempfile
import time

from ament_index_python.packages import get_package_prefix


# ROS domain ids a test or benchmark run may take: 1..101 (0 is everybody's default; above
# 101 Fast DDS's port numbers can overlap the Linux ephemeral range).
DOMAIN_IDS = range(1, 102)
_held_domain_locks = {}


def processes_in_domain(domain=None):
    """
    Return the processes started with ROS_DOMAIN_ID in their environment: {pid: argv}.

    `domain` given: only those of that id (an int); else {domain: {pid: argv}} for every id.
    This process is left out. Read from /proc/<pid>/environ (the environment a process was
    started with; a variable set later inside a process is not seen); processes of other users
    and zombies cannot be read and are not listed.
    """
    me = os.getpid()
    found = {}
    for entry in os.scandir('/proc'):
        if not entry.name.isdigit() or int(entry.name) == me:
            continue
        try:
            with open(f'/proc/{entry.name}/environ', 'rb') as f:
                env = f.read().split(b'\0')
            value = next((v[len(b'ROS_DOMAIN_ID='):] for v in env
                          if v.startswith(b'ROS_DOMAIN_ID=')), None)
            if value is None or not value.isdigit():
                continue
            with open(f'/proc/{entry.name}/cmdline', 'rb') as f:
                argv = f.read().rstrip(b'\0').replace(b'\0', b' ').decode(errors='replace')
        except OSError:
            continue
        found.setdefault(int(value), {})[int(entry.name)] = argv
    return found if domain is None else found.get(int(domain), {})


def reserve_domain_id(start=None, lock_dir=None) -> int:
    """
    Reserve a ROS domain id no other run on this machine holds, held until this process exits.

    Each id has a lock file (`<tmp>/parabot-ros-domain-<id>.lock`); the first id, from `start`
    (default: from the PID) round the range, whose lock this process can take without waiting
    and that no running process was started in (`processes_in_domain`: e.g. a node left over
    by a run that was killed, which holds no lock but still answers in its domain) is
    returned, its lock kept open. The OS drops the lock when the process ends, even on a
    crash, so a stale file never blocks an id. RuntimeError if all are taken.
    """
    lock_dir = Path(lock_dir or tempfile.gettempdir())
    ids = list(DOMAIN_IDS)
    first = (os.getpid() if start is None else start) % len(ids)
    in_use = processes_in_domain()
    for k in range(len(ids)):
        domain = ids[(first + k) % len(ids)]
        key = (str(lock_dir), domain)
        if key in _held_domain_locks or domain in in_use:
            continue
        fd = os.open(lock_dir / f'parabot-ros-domain-{domain}.lock', os.O_CREAT | os.O_RDWR,
                     0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        _held_domain_locks[key] = fd
        return domain
    raise RuntimeError(f'reserve_domain_id: every ROS domain id {ids[0]}..{ids[-1]} is held '
                       f'by another run on this machine (locks in {lock_dir}) or used by '
                       f'a running process ({len(in_use)} ids)')


def node_executable(node: str, package: str = 'parabot_control') -> str:
    """install/<pkg>/lib/<pkg>/<node>: what `ros2 run <pkg> <node>` execs."""
    exe = Path(get_package_prefix(package)) / 'lib' / package / node
    if not exe.is_file():
        raise FileNotFoundError(f'{package} has no executable {node!r} ({exe})')
    return str(exe)


def config_dir() -> Path:
    """
    Return the config directory.

    The repository's config/ when running from a checkout, else the installed share dir.
    """
    root = os.environ.get('PARABOT_ROOT')
    if root and (Path(root) / 'config').is_dir():
        return Path(root) / 'config'
    from ament_index_python.packages import get_package_share_directory
    return Path(get_package_share_directory('parabot_control')) / 'config'


DDS_PROFILES_FILE = 'fastdds_profiles.xml'


def use_dds_profiles(environ=None):
    """
    Point Fast DDS at config/fastdds_profiles.xml unless the environment names a file already.

    Called before rclpy.init by every node's main (node_util.node_main) and by the tests'
    set-up; processes started from there inherit it. Nothing changes when another RMW is
    chosen (RMW_IMPLEMENTATION) or FASTRTPS_DEFAULT_PROFILES_FILE is set (the user's own file
    wins: the README says what to copy into it). Returns the path set, or None.
    """
    environ = os.environ if environ is None else environ
    if environ.get('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp') != 'rmw_fastrtps_cpp' or \
            environ.get('FASTRTPS_DEFAULT_PROFILES_FILE'):
        return None
    path = config_dir() / DDS_PROFILES_FILE
    if not path.is_file():
        return None
    environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(path)
    return str(path)


class ManagedProcess:
    """
    One program in its own process and session, stopped by its PID.

    `stop()` sends SIGINT and waits, escalating only on timeout. Output goes to `log_path` (or
    is inherited); `pass_fds` are kept open in the child (subprocess.Popen's).
    """

    def __init__(self, name: str, cmd, env=None, log_path=None, pass_fds=()):
        self.name = name
        self.cmd = list(cmd)
        self._log = open(log_path, 'wb') if log_path else None
        self.proc = subprocess.Popen(
            self.cmd, env=env, stdin=subprocess.DEVNULL,
            stdout=self._log if self._log else None,
            stderr=subprocess.STDOUT if self._log else None,
            pass_fds=tuple(pass_fds),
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


class NodeProcess(ManagedProcess):
    """
    One node in its own process (a ManagedProcess).

    `prefix`: argv put before the node's executable, of a program that execs it in the same
    process (e.g. a network-namespace launcher), so that the PID, and the SIGINT sent to it,
    are the node's.
    """

    def __init__(self, node: str, params_file=None, ros_args=(), env=None, log_path=None,
                 package='parabot_control', prefix=()):
        self.node = node
        cmd = [node_executable(node, package)]
        # The parameter file first: with ROS 2 arguments the last one wins, so explicit
        # `-p name:=value` overrides in ros_args beat the file.
        ros = ['--params-file', str(params_file)] if params_file is not None else []
        ros += list(ros_args)
        if ros:
            cmd += ['--ros-args'] + ros
        super().__init__(node, list(prefix) + cmd, env=env, log_path=log_path)


def _pid_alive(pid: int) -> bool:
    try:
        os.waitpid(pid, os.WNOHANG)         # our child: reap it if it has ended
    except ChildProcessError:
        pass
    try:
        with open(f'/proc/{pid}/stat') as f:
            return f.read().rsplit(')', 1)[1].split()[0] != 'Z'
    except (OSError, IndexError):
        return False


def stop_pid(pid: int, timeout_s: float = 10.0) -> bool:
    """
    Stop a process that is not a ManagedProcess of ours, by its PID.

    SIGINT, wait; SIGTERM, wait; SIGKILL. True if it has ended.
    """
    for sig, wait_s in ((signal.SIGINT, timeout_s), (signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0)):
        if not _pid_alive(pid):
            return True
        try:
            os.kill(pid, sig)
        except ProcessLookupError:
            return True
        wait_until(lambda: not _pid_alive(pid), wait_s)
    return not _pid_alive(pid)


def stop_all(processes, timeout_s: float = 10.0):
    """Stop in reverse start order; returns {name: exit code}."""
    codes = {}
    for p in reversed(list(processes)):
        codes[p.name] = p.stop(timeout_s)
    return codes


def wait_until(predicate, timeout_s: float, period_s: float = 0.05) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(period_s)
    return bool(predicate())
