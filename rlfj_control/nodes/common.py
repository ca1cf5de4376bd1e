"""What every rlfj node shares: parameters from the specs, QoS profiles, the main loop."""
from __future__ import annotations

import os
import signal
import sys
import time
from typing import Any, Callable, Sequence

import rclpy
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType, SetParametersResult)
from rclpy._rclpy_pybind11 import RCLError
from rclpy.duration import Duration
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from rlfj_control.core.params import ParameterError, ParamSpec, validate

# Per-step data (states, commands, controller state, /clock): reliable, so a lockstep loop and
# the recorder lose nothing. The depth is the writer's history too: a reliable KEEP_LAST writer
# drops its oldest unacknowledged sample when full, so it must hold what a reader that stalls
# for a moment (the recorder flushing a chunk on a loaded machine) has not acknowledged yet:
# 1000 samples, a second at 1 kHz.
STREAM_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
# What the control loop reads (the controller's states, the plant's commands): reliable, but
# only a short queue: a reader that fell behind (a stalled process) then takes the newest
# samples instead of working through a backlog that never shrinks (in realtime an old sample is
# worth nothing). 20 samples is 20 ms at 1 kHz; lockstep has one sample in flight.
CONTROL_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=20,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
# Fault requests and events: rare, and a late joiner must still see them.
EVENT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)

_ROS_TYPES = {
    'double': ParameterType.PARAMETER_DOUBLE,
    'integer': ParameterType.PARAMETER_INTEGER,
    'bool': ParameterType.PARAMETER_BOOL,
    'string': ParameterType.PARAMETER_STRING,
    'double_array': ParameterType.PARAMETER_DOUBLE_ARRAY,
    'string_array': ParameterType.PARAMETER_STRING_ARRAY,
}


def _descriptor(spec: ParamSpec) -> ParameterDescriptor:
    d = ParameterDescriptor(
        name=spec.name, type=_ROS_TYPES[spec.kind],
        description=f'{spec.description} [{spec.unit}]',
        additional_constraints=spec.rule())
    if spec.kind == 'double' and spec.minimum is not None and spec.maximum is not None:
        d.floating_point_range = [FloatingPointRange(
            from_value=float(spec.minimum), to_value=float(spec.maximum), step=0.0)]
    if spec.kind == 'integer' and spec.minimum is not None and spec.maximum is not None:
        d.integer_range = [IntegerRange(
            from_value=int(spec.minimum), to_value=int(spec.maximum), step=0)]
    return d


def _plain(value: Any) -> Any:
    """rclpy array parameters arrive as array.array or tuples: make lists."""
    if hasattr(value, 'tolist'):
        return value.tolist()
    if isinstance(value, tuple):
        return list(value)
    return value


_TYPE_WORDS = {'double': 'a floating-point number (write 110.0, not 110)',
               'integer': 'an integer', 'bool': 'true or false', 'string': 'a string',
               'double_array': 'a list of floating-point numbers (write [5.0, 5.0])',
               'string_array': 'a list of strings'}


def _declare_problem(spec: ParamSpec, exc: Exception) -> str:
    """rclpy's refusal of a given value (wrong type, outside the descriptor's range) as one
    line naming the parameter and its rule."""
    if isinstance(exc, InvalidParameterTypeException):
        return (f"parameter '{spec.name}': expected {_TYPE_WORDS[spec.kind]}, "
                f'the rule is: {spec.rule()}')
    value = getattr(exc, 'args', [''])[0]
    return f"parameter '{spec.name}' breaks the rule: {spec.rule()} ({value})"


def params_file_problem(args: Sequence[str] | None) -> str:
    """Why a --params-file named in ``args`` (sys.argv when None) cannot be used, or ''.

    rcl parses these files in rclpy.init and fails with a multi-line traceback; checking them
    first gives a one-line message naming the file and the line.
    """
    import yaml

    argv = list(sys.argv if args is None else args)
    for flag, path in zip(argv, argv[1:]):
        if flag != '--params-file':
            continue
        try:
            with open(path, encoding='utf-8') as f:
                data = yaml.safe_load(f)
        except OSError as exc:
            return f'cannot read parameters file {path}: {exc.strerror}'
        except yaml.YAMLError as exc:
            mark = getattr(exc, 'problem_mark', None)
            where = f' at line {mark.line + 1}, column {mark.column + 1}' if mark else ''
            what = getattr(exc, 'problem', None) or str(exc).splitlines()[0]
            return f'parameters file {path} is not valid YAML{where}: {what}'
        if not isinstance(data, dict):
            return f'parameters file {path}: expected a mapping of node names to parameters'
    return ''


def declare_parameters(node: Node, specs: Sequence[ParamSpec],
                       on_change: Callable[[dict], None] | None = None) -> dict[str, Any]:
    """Declare every spec on ``node`` and return the validated values.

    Raises ParameterError (naming the parameter and the rule) when a value given on the
    command line or in a params file breaks a rule. With ``on_change``, run-time changes are
    validated as a whole set and then handed to it; an invalid change is refused with the
    reason. Without it, parameters are read-only after start-up.

    A ParameterError destroys ``node`` before it propagates. The node cannot run anyway, and
    destroying it here is an explicit call. Otherwise the rcl node would be torn down in the
    garbage collection of the exception's traceback, with the GIL held. That teardown once
    spun for minutes in a clean-clone CI run of 12 such processes (py-spy: the main thread in
    clock_gettime under the implicit ``del exc`` of spin_node's handler).
    """
    try:
        for spec in specs:
            try:
                node.declare_parameter(spec.name, spec.default, _descriptor(spec))
            except (InvalidParameterTypeException, InvalidParameterValueException) as exc:
                raise ParameterError(_declare_problem(spec, exc)) from None
        values = validate(specs, {s.name: _plain(node.get_parameter(s.name).value)
                                  for s in specs})
    except ParameterError:
        node.destroy_node()
        raise

    def on_set(params) -> SetParametersResult:
        if on_change is None:
            return SetParametersResult(successful=False,
                                       reason='parameters of this node are read-only')
        proposed = {s.name: _plain(node.get_parameter(s.name).value) for s in specs}
        proposed.update({p.name: _plain(p.value) for p in params})
        try:
            new = validate(specs, proposed)
        except ParameterError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        on_change(new)
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)
    return values


def spin_node(make_node: Callable[[], Node], args: Sequence[str] | None = None,
              in_loop: bool = False) -> int:
    """init, build the node, spin until Ctrl-C / SIGTERM / the node sets ``done``, clean up.

    ``in_loop``: the node is one end of the control loop (plant, controller): such a node polls
    its executor instead of sleeping in it, unless RLFJ_WAIT=block (see WAIT_ENV).

    SIGINT and SIGTERM only ask the loop to stop (rclpy's own handlers would shut the context
    down under the node's feet): the node then still has its context, so a node with a
    ``drain_counter()`` (the recorder, the controller) keeps taking the messages already on
    their way until none has come for DRAIN_QUIET_S or its ``drain_budget()`` has come (its
    queues' depth, :func:`_drain`), every publisher waits until its readers have acknowledged
    what it sent, and ``close()`` runs before the node is destroyed.
    A ParameterError at start-up (a malformed params file included) is printed as one line
    and exits with status 2.
    """
    problem = params_file_problem(args)
    if problem:
        print(f'[ERROR] bad parameter: {problem}', file=sys.stderr)
        return 2
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except RCLError as exc:         # e.g. a params file rcl's own parser refuses
        text = ' '.join(str(exc).split())
        print(f'[ERROR] bad parameter: {text}', file=sys.stderr)
        return 2
    stop = []
    previous = {sig: signal.signal(sig, lambda *_: stop.append(True))
                for sig in (signal.SIGINT, signal.SIGTERM)}
    node = None
    status = 0
    try:
        choices = {}
        for env, default, parse in ((EXECUTOR_ENV, DEFAULT_EXECUTOR, make_executor),
                                    (WAIT_ENV, DEFAULT_WAIT, wait_mode)):
            try:
                choices[env] = parse(os.environ.get(env, default))
            except ValueError as exc:
                print(f'[ERROR] environment variable {env}: {exc}', file=sys.stderr)
                return 2
        executor = choices[EXECUTOR_ENV]
        poll = in_loop and choices[WAIT_ENV] == 'poll'
        node = make_node()
        executor.add_node(node)
        if poll:
            node.get_logger().info(f'{WAIT_ENV}=poll: polling for messages instead of '
                                   f'sleeping ({WAIT_ENV}=block sleeps)')
        timeout_s = 0.0 if poll else 0.1
        while rclpy.ok() and not stop and not getattr(node, 'done', False):
            executor.spin_once(timeout_sec=timeout_s)
        status = getattr(node, 'exit_status', 0)
        if hasattr(node, 'drain_counter'):
            taken, budget = _drain(executor, node)
            node.get_logger().info(f'stopping: took {taken} message(s) already on their way '
                                   f'(at most {budget})')
        for pub in node.publishers:     # what is sent reaches the readers before we exit
            pub.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S))
        counted = getattr(node, 'counted_publishers', None)
        if counted:
            print(f'[{node.get_name()}] published: ' + ', '.join(
                f'{p.topic} {p.count}' for p in counted), flush=True)
    except ParameterError as exc:
        print(f'[ERROR] bad parameter: {exc}', file=sys.stderr)
        status = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            close = getattr(node, 'close', None)
            if close is not None:
                close()
            node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return status


EXECUTORS = ('single', 'events')
# The executor every node spins in (benchmarks/run.py measures both): the EventsExecutor,
# which dispatches from C++ without rebuilding a Python wait set per callback, answers a
# round trip faster than the SingleThreadedExecutor. RLFJ_EXECUTOR=single selects the other.
EXECUTOR_ENV = 'RLFJ_EXECUTOR'
DEFAULT_EXECUTOR = 'events'
# How the plant and the controller wait for their next message: 'poll' (default: spin_once with
# a zero timeout, in a loop) or 'block' (sleep in spin_once until something arrives). On this
# machine a process that slept for a millisecond pays tens of us before its first work (the
# benchmark's floor_wake_cost_us), and the controller's law took 3x its hot-loop time in the
# node. Polling keeps both ends of the loop awake: the EventsExecutor's zero-timeout spin_once
# returns after about 60 us here, 0.2 cores when idle (the single-threaded executor's spins:
# 0.6 cores). Measured (README, Benchmarks): a lockstep real-time factor 30-50 % higher, and in
# realtime a p99 latency and missed periods mostly lower. The recorder and the fault injector
# block.
WAIT_ENV = 'RLFJ_WAIT'
WAITS = ('poll', 'block')
DEFAULT_WAIT = 'poll'


def wait_mode(kind: str) -> str:
    """'poll' or 'block' (RLFJ_WAIT); ValueError naming the choices otherwise."""
    if kind not in WAITS:
        raise ValueError(f"wait {kind!r}: expected one of {', '.join(WAITS)}")
    return kind


class CountedPublisher:
    """A publisher that counts what it published (printed at exit: the benchmark compares
    these counts with the bag's)."""

    def __init__(self, node: Node, msg_type, topic: str, qos) -> None:
        self.publisher = node.create_publisher(msg_type, topic, qos)
        self.topic = topic
        self.count = 0
        if not hasattr(node, 'counted_publishers'):
            node.counted_publishers = []
        node.counted_publishers.append(self)

    def publish(self, msg) -> None:
        self.publisher.publish(msg)
        self.count += 1

    def get_subscription_count(self) -> int:
        return self.publisher.get_subscription_count()


def make_executor(kind: str = 'single'):
    """The executor a node spins in: 'single' (rclpy's SingleThreadedExecutor) or 'events'
    (rclpy.experimental's EventsExecutor: callbacks dispatched from C++ as events arrive)."""
    if kind == 'events':
        from rclpy.experimental.events_executor import EventsExecutor
        return EventsExecutor()
    if kind != 'single':
        raise ValueError(f"executor {kind!r}: expected one of {', '.join(EXECUTORS)}")
    return SingleThreadedExecutor()


ACK_TIMEOUT_S = 5.0
DRAIN_QUIET_S = 0.3
DRAIN_LIMIT_S = 10.0


def _drain(executor: SingleThreadedExecutor, node: Node) -> tuple[int, int]:
    """Spin until no message has arrived for DRAIN_QUIET_S, at most DRAIN_LIMIT_S, and until
    ``node.drain_budget()`` messages have come, what its queues can hold when the stop comes: the
    messages already on their way. A source that runs on (the controller stopped alone while
    the plant or a robot streams on) is then not followed for DRAIN_LIMIT_S: without the
    budget a controller stopped so kept controlling for the 10 s (test_reliability.py).
    Returns (messages taken, the budget)."""
    deadline = time.monotonic() + DRAIN_LIMIT_S
    start = count = node.drain_counter()
    budget = node.drain_budget()
    quiet_since = time.monotonic()
    while (time.monotonic() < deadline and time.monotonic() - quiet_since < DRAIN_QUIET_S
           and count - start < budget):
        executor.spin_once(timeout_sec=0.05)
        if node.drain_counter() != count:
            count, quiet_since = node.drain_counter(), time.monotonic()
    return count - start, budget


# --- /diagnostics ---------------------------------------------------------------------------
DIAGNOSTICS = '/diagnostics'
# Reliable and transient local (the last 10 kept for late joiners): a recorder whose
# subscription is matched after a node's first reports still records them.
DIAGNOSTICS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
DIAGNOSTICS_PERIOD_S = 1.0      # every node that reports publishes once a second
RECENT_S = 5.0                  # rejections this recent keep a status at WARN
OK, WARN, ERROR = 0, 1, 2       # diagnostic_msgs/DiagnosticStatus levels (bytes on the wire)


def diagnostic_status(name: str, level: int, message: str, values: dict[str, Any]):
    """A diagnostic_msgs/DiagnosticStatus; values become key/value strings."""
    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

    def text(v: Any) -> str:
        if isinstance(v, float):
            return f'{v:.6g}'
        return str(v).lower() if isinstance(v, bool) else str(v)

    return DiagnosticStatus(level=bytes([level]), name=name, message=message,
                            hardware_id='rlfj',
                            values=[KeyValue(key=k, value=text(v)) for k, v in values.items()])


def diagnostic_array(node: Node, statuses: Sequence) -> Any:
    """A diagnostic_msgs/DiagnosticArray of ``statuses`` stamped with the node's clock now."""
    from diagnostic_msgs.msg import DiagnosticArray

    msg = DiagnosticArray(status=list(statuses))
    msg.header.stamp = node.get_clock().now().to_msg()
    return msg
