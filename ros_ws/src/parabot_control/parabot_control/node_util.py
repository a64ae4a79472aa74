"""Small helpers shared by the nodes: parameter declaration and the robot config path."""

import functools
import os
import sys

from ament_index_python.packages import get_package_share_directory, PackageNotFoundError
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor


class StartupError(SystemExit):
    """
    Refusal of a node to start: one line that says why, exit status 2.

    A node refuses to start: ``str(exc)`` is the one line that says why (node, parameter,
    value, what is allowed); the process exits with status 2 and no traceback. Raise it with
    `refuse`, let `node_main` (or `spin_node`) print it.
    """

    EXIT_STATUS = 2

    def __init__(self, message: str):
        super().__init__(message)
        self.message = message
        self.code = self.EXIT_STATUS

    def __str__(self):
        return self.message


def refuse(node_name: str, parameter: str, value, allowed: str):
    """
    Raise the one refusal of a bad parameter (exit status 2).

    Raise the one refusal of a bad parameter: ``<node>: parameter <name>=<value>: allowed
    <allowed>`` (exit status 2). Every node refuses a bad parameter this way.
    """
    raise StartupError(f'{node_name}: parameter {parameter}={value!r}: allowed {allowed}')


def node_main(main):
    """
    Decorate a node's ``main()``: a `StartupError` becomes one line and exit status 2.

    Decorator for a node's ``main()``: a `StartupError` raised while starting becomes its
    one line on stderr and exit status 2 (never a traceback); other exits pass through.
    Before it runs, Fast DDS is pointed at parabot's profiles (`processes.use_dds_profiles`).
    """
    @functools.wraps(main)
    def wrapper(*args, **kwargs):
        from parabot_control.processes import use_dds_profiles
        use_dds_profiles()          # before rclpy.init: Fast DDS reads it once
        try:
            return main(*args, **kwargs)
        except StartupError as exc:
            print(exc.message, file=sys.stderr, flush=True)
            try:
                import rclpy
                rclpy.try_shutdown()
            except Exception:       # noqa: BLE001 - shutting down after a refusal, best effort
                pass
            sys.exit(StartupError.EXIT_STATUS)
    return wrapper


def installed_robot_config() -> str:
    """share/parabot_model/config/parabot.yaml of the installed workspace."""
    try:
        share = get_package_share_directory('parabot_model')
    except PackageNotFoundError:
        share = ''
    path = os.path.join(share, 'config', 'parabot.yaml')
    if share and os.path.isfile(path):
        return path
    from parabot_model.description import default_config_path
    return str(default_config_path())


def robot_config_parameter(node) -> str:
    """Declare `robot_config` (a path; '' = the installed config/parabot.yaml) and resolve it."""
    path = declare(node, 'robot_config', '',
                   "Path of the robot description YAML ('' = installed config/parabot.yaml)",
                   read_only=True)
    return path or installed_robot_config()


def load_node_robot(node_name: str, path: str, prepare=None):
    """
    Load the robot of a node's `robot_config` and run `prepare(robot)` on it.

    The robot of a node's `robot_config`, with `prepare(robot)` run on it (build the models
    the node needs now, not on its first message). A bad file ends the node at start-up with
    one line naming the node, the parameter and the problem (ConfigError names key and value).
    """
    from parabot_model import ConfigError, load_robot
    try:
        robot = load_robot(path)
        if prepare is not None:
            prepare(robot)
    except (ConfigError, OSError) as exc:
        raise StartupError(f'{node_name}: robot_config: {exc}') from None
    return robot


def warn_if_slow_dynamics(node, robot):
    """
    Log once at start-up when the dynamics run without the generated code.

    Log once at start-up when the dynamics run without the generated code (identified
    parameters outside its pattern, say): every torque then costs the reference recursion.
    """
    reason = robot.dynamics.fast_path_reason
    if reason:
        node.get_logger().warning(
            f'dynamics: the generated fast path is off: {reason}')
    return reason


def declare(node, name, default, description, *, read_only=False, low=None, high=None):
    """
    Declare a parameter with a descriptor (description with unit, range, read_only).

    The range has the parameter's own type: `IntegerRange` for an int default (bounds and step 1),
    `FloatingPointRange` for a float; rclpy then refuses a value outside it at set time.
    """
    desc = ParameterDescriptor(description=description, read_only=read_only)
    if low is not None or high is not None:
        if isinstance(default, int) and not isinstance(default, bool):
            desc.integer_range = [IntegerRange(
                from_value=int(low if low is not None else -2**63),
                to_value=int(high if high is not None else 2**63 - 1), step=1)]
        else:
            desc.floating_point_range = [FloatingPointRange(
                from_value=float(low if low is not None else -1e300),
                to_value=float(high if high is not None else 1e300), step=0.0)]
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
    try:
        return node.declare_parameter(name, default, desc).value
    except InvalidParameterValueException as exc:      # outside the range
        refuse(node.get_name(), name, _Raw(_quoted(exc, r'value \((.*)\) for parameter')),
               _range_text(desc, default))
    except InvalidParameterTypeException as exc:       # wrong type (a string for a number)
        kind = _TYPE_NAMES.get(type(default), type(default).__name__)
        ranged = list(desc.integer_range) or list(desc.floating_point_range)
        refuse(node.get_name(), name, _Raw(_quoted(exc, r"to '(.*)' of type")),
               f'{kind} in {_range_text(desc, default)}' if ranged else kind)


_TYPE_NAMES = {int: 'an integer', float: 'a number', str: 'a string', bool: 'true or false',
               list: 'a list'}


class _Raw(str):
    """A value already in text form (rclpy's exceptions give it only inside their message)."""

    def __repr__(self):
        return str(self)


def _quoted(exc, pattern) -> str:
    import re
    match = re.search(pattern, str(exc.args[0]) if exc.args else '')
    return match.group(1) if match else '?'


def _range_text(desc, default) -> str:
    """'[low, high]' of a descriptor's range, or 'any value of type <type>'."""
    rng = list(desc.integer_range) or list(desc.floating_point_range)
    if rng:
        return f'[{rng[0].from_value:g}, {rng[0].to_value:g}]'
    return 'any value'


def joint_angle_map(robot):
    """
    Return the model's loop-closure map (theta0, G), read once by a node.

    (theta0 (7,), G (7, 4)) with robot.joint_angles(q) == theta0 + G @ q: the model's
    loop-closure map (geometry.Geometry.closure_map), read once by a node.
    """
    return robot.geometry.closure_map()


# Writer history of the 250 Hz-1 kHz streams (/parabot/reference, /parabot/feedforward,
# /joint_states): KEEP_LAST, reliable. A reliable reader that falls behind gets a lost sample
# again only while the writer still holds it; at ROS's default depth 10 (40 ms at 250 Hz) a
# normal-priority subscriber on a loaded machine (a recorder, a plot, a test) lost 48-560 ms
# of a stream that was published on time. 250 samples hold one second at 250 Hz; it costs
# memory only (KEEP_LAST never blocks the writer). The nodes' own readers keep depth 10.
STREAM_HISTORY_DEPTH = 250


def stream_qos():
    """Return the QoS of a parabot stream's publisher (see STREAM_HISTORY_DEPTH)."""
    from rclpy.qos import QoSProfile
    return QoSProfile(depth=STREAM_HISTORY_DEPTH)


def set_realtime_priority(node, priority) -> str:
    """
    Set SCHED_FIFO at `priority` for the calling thread, the one that will spin `node`.

    SCHED_FIFO at `priority` (1..99) for the calling thread, the one that will spin `node`
    (0: leave normal scheduling). Only that thread: putting the process's DDS threads at
    SCHED_FIFO too was tried (the sim then took its reference on time under a CPU burner) and
    undone, because in full test runs on a quiet machine the streams then stalled for up to
    0.6 s (benchmarks/RESULTS.md, third soak). Returns '' or why it was refused (no
    CAP_SYS_NICE, rtprio limit), which is also logged as a warning: the node then runs at
    normal priority.
    """
    from .realtime import set_fifo
    refused = set_fifo(priority)
    if refused:
        refused = f'realtime_priority {priority}: {refused}; normal scheduling'
        node.get_logger().warning(refused)
    return refused


@node_main
def init_with_stop_flag(args=None):
    """
    Return a threading.Event set by SIGINT/SIGTERM, after rclpy.init without its handlers.

    rclpy's own handler shuts the context down at once: a node's last log lines at
    destroy_node then find rosout's publisher gone ("Failed to publish log message to rosout:
    publisher's context is invalid"), and a publisher still in use raises. With this flag a
    node's main() leaves its spin loop, destroys the node (its publishers), and only then
    shuts the context down.
    """
    import signal
    import threading

    import rclpy
    from rclpy.signals import SignalHandlerOptions
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    return stop


def spin_node(node_class, args=None):
    """
    Run a node of `node_class` until SIGINT or SIGTERM (a spinning node's `main()`).

    init, build the node, spin it on a single-threaded executor until a signal, then destroy
    the node and shut down (STYLE.md's main pattern), in that order: the signal only sets a
    flag (rclpy's own handler would shut the context down while the executor is taking a
    message, a RuntimeError at exit, and the node's last log lines would find rosout's
    publisher gone). A `StartupError` while building the node is its one line and exit
    status 2.
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    stop = init_with_stop_flag(args)
    node = None
    executor = SingleThreadedExecutor()
    try:
        node = node_class()
        executor.add_node(node)
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
