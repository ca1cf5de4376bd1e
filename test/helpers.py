"""Helpers for tests that run real ROS nodes: child processes, discovery, waiting.

The fixtures wrapping these live in conftest.py (``node_process``, ``ros_node``). Every
process of a test run uses the run's ROS_DOMAIN_ID (set by conftest.py) and
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, so parallel runs on one machine do not meet.
"""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Callable, Sequence

ROOT = Path(__file__).resolve().parents[1]


def child_env(extra: dict[str, str] | None = None) -> dict[str, str]:
    """The environment for a node process: this run's ROS settings, the repository's sources
    first on PYTHONPATH (so a child imports the code under test, not an older installed copy)."""
    env = dict(os.environ)
    paths = [p for p in env.get('PYTHONPATH', '').split(os.pathsep) if p]
    env['PYTHONPATH'] = os.pathsep.join([str(ROOT)] + paths)
    env['PYTHONUNBUFFERED'] = '1'
    env.update(extra or {})
    return env


class NodeProcess:
    """A node started as ``python -m MODULE ARGS``; its stdout and stderr are collected.

    ``prefix`` goes before the command, e.g. ``['ip', 'netns', 'exec', NS]`` (which execs the
    command, so signals reach the node itself)."""

    def __init__(self, module: str, args: Sequence[str] = (), cwd: Path | None = None,
                 env: dict[str, str] | None = None, prefix: Sequence[str] = ()) -> None:
        self.module = module
        self.proc = subprocess.Popen(
            [*prefix, sys.executable, '-m', module, *args], cwd=str(cwd or ROOT),
            env=child_env(env),
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.stdout: list[str] = []
        self.stderr: list[str] = []
        self._threads = [threading.Thread(target=self._pump, args=(s, out), daemon=True)
                         for s, out in ((self.proc.stdout, self.stdout),
                                        (self.proc.stderr, self.stderr))]
        for t in self._threads:
            t.start()

    @staticmethod
    def _pump(stream, out: list[str]) -> None:
        """Collect the lines of one output stream until it closes."""
        for line in stream:
            out.append(line.rstrip('\n'))

    def output(self) -> str:
        """Everything printed so far, stdout then stderr."""
        return '\n'.join(['--- stdout:', *self.stdout, '--- stderr:', *self.stderr])

    def wait_for_line(self, pattern: str, timeout: float = 20.0) -> re.Match:
        """Wait until a stdout line matches ``pattern`` (regex); fail with the output if not."""
        rx = re.compile(pattern)
        deadline = time.monotonic() + timeout
        seen = 0
        while time.monotonic() < deadline:
            for line in self.stdout[seen:]:
                seen += 1
                if m := rx.search(line):
                    return m
            if self.proc.poll() is not None and seen == len(self.stdout):
                time.sleep(0.2)     # let the pump threads finish
                if seen == len(self.stdout):
                    break
            time.sleep(0.05)
        raise AssertionError(f'{self.module}: no line matching {pattern!r} within '
                             f'{timeout} s (exit status {self.proc.poll()})\n{self.output()}')

    def signal(self, sig: int = signal.SIGINT) -> None:
        """Send ``sig`` (SIGINT: Ctrl-C) to the process if it still runs."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)

    def wait(self, timeout: float = 20.0) -> int:
        """Wait for the exit status; kill and fail if it does not exit in time."""
        try:
            code = self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(5)
            raise AssertionError(f'{self.module} did not exit within {timeout} s\n'
                                 f'{self.output()}') from None
        for t in self._threads:
            t.join(5)
        return code

    def stop(self) -> None:
        """SIGINT, then kill if needed: for teardown; never raises."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)


def wait_until(predicate: Callable[[], bool], timeout: float, spin: Callable[[], None] | None
               = None, what: str | Callable[[], str] = 'condition') -> None:
    """Call ``spin`` (if given) until ``predicate()`` holds; AssertionError after ``timeout``.

    ``what`` names the condition in the error; a callable is asked then (to show a state).
    """
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            text = what() if callable(what) else what
            raise AssertionError(f'timed out after {timeout} s waiting for {text}')
        if spin is not None:
            spin()
        else:
            time.sleep(0.05)


def wait_for_subscribers(publishers: Sequence, count: int = 1, timeout: float = 20.0) -> None:
    """Wait until every publisher is matched with at least ``count`` subscriptions."""
    for pub in publishers:
        wait_until(lambda: pub.get_subscription_count() >= count, timeout,
                   what=f'{count} subscriber(s) of {pub.topic_name}')


# --- Messages of every system topic, with values that identify their sample. ---

JOINTS = ['joint1', 'joint2']
STREAM_TOPICS = ('/joint_states', '/motor_states', '/motor_commands', '/controller_state',
                 '/clock')
FAULT_TOPICS = ('/fault_requests', '/fault_events')


def step_messages(i: int) -> list[tuple[str, object]]:
    """One sample ``i`` (stamp i ms) of every stream topic, as rclpy messages."""
    from rlfj_msgs.msg import ControllerState, MotorCommand
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    from rlfj_control.nodes.wire import motor_names

    def stamped(msg):
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(i * 1_000_000, 1_000_000_000)
        return msg

    js = stamped(JointState(name=JOINTS, position=[0.001 * i, -0.001 * i],
                            velocity=[float(i), 2.0 * i], effort=[0.5 * i, -0.5 * i]))
    ms = stamped(JointState(name=motor_names(JOINTS), position=[i + 0.1 * k for k in range(4)],
                            velocity=[-float(i)] * 4, effort=[0.25 * i] * 4))
    mc = stamped(MotorCommand(joint_names=JOINTS, u_m1=[float(i), i + 0.5],
                              u_m2=[-float(i), -i - 0.5]))
    cs = stamped(ControllerState(law='robust', joint_names=JOINTS, e_l=[1e-3 * i, 2e-3 * i],
                                 r_l=[3e-3 * i, 4e-3 * i], u_m1=[float(i), i + 0.5],
                                 u_m2=[-float(i), -i - 0.5], q_d=[1.0, 2.0], rho_l=1.5,
                                 x_norm=0.5 * i))
    clock = Clock()
    clock.clock.sec, clock.clock.nanosec = divmod(i * 1_000_000, 1_000_000_000)
    return [('/joint_states', js), ('/motor_states', ms), ('/motor_commands', mc),
            ('/controller_state', cs), ('/clock', clock)]


def fault_message(k: int):
    """Fault event number ``k``: alternately FAILED / RESTORED, actuator 1 or 2."""
    from rlfj_msgs.msg import FaultEvent

    msg = FaultEvent(joint=JOINTS[k % 2], actuator=1 + k % 2,
                     kind=FaultEvent.FAILED if k % 2 == 0 else FaultEvent.RESTORED,
                     source=f'test{k}')
    msg.header.stamp.sec = k
    return msg


def check_step_values(data, n: int) -> None:
    """Assert that a read bag holds samples 0..n-1 of :func:`step_messages`, in order."""
    import numpy as np

    from rlfj_control.nodes.wire import motor_names

    i = np.arange(n)
    js, ms, mc, cs = data.joint_states, data.motor_states, data.motor_commands, \
        data.controller_state
    np.testing.assert_allclose(js.stamp, i * 1e-3, rtol=0, atol=1e-12)
    assert js.names == JOINTS and ms.names == motor_names(JOINTS)
    np.testing.assert_array_equal(js.position, np.c_[0.001 * i, -0.001 * i])
    np.testing.assert_array_equal(js.velocity, np.c_[i, 2.0 * i])
    np.testing.assert_array_equal(js.effort, np.c_[0.5 * i, -0.5 * i])
    np.testing.assert_array_equal(ms.position, np.stack([i + 0.1 * k for k in range(4)], axis=1))
    np.testing.assert_array_equal(ms.effort, np.tile(0.25 * i, (4, 1)).T)
    assert mc.joint_names == JOINTS and cs.joint_names == JOINTS
    np.testing.assert_array_equal(mc.u_m1, np.c_[i, i + 0.5])
    np.testing.assert_array_equal(mc.u_m2, np.c_[-i, -i - 0.5])
    np.testing.assert_array_equal(cs.e_L, np.c_[1e-3 * i, 2e-3 * i])
    np.testing.assert_array_equal(cs.r_L, np.c_[3e-3 * i, 4e-3 * i])
    np.testing.assert_array_equal(cs.u_m1, mc.u_m1)
    np.testing.assert_array_equal(cs.u_m2, mc.u_m2)
    np.testing.assert_array_equal(cs.x_norm, 0.5 * i)
    np.testing.assert_allclose(data.clock, i * 1e-3, rtol=0, atol=1e-12)


def diagnostics_of(msg) -> dict[str, tuple[int, str, dict[str, str]]]:
    """A DiagnosticArray as {name: (level, message, {key: value})}."""
    return {s.name: (s.level[0] if isinstance(s.level, bytes) else int(s.level), s.message,
                     status_values(s)) for s in msg.status}


def status_values(status) -> dict[str, str]:
    """The key-value pairs of a DiagnosticStatus."""
    return {kv.key: kv.value for kv in status.values}


def last_diagnostics(bag: Path, name: str) -> dict[str, str]:
    """The key-value pairs of the last /diagnostics status called ``name`` in the bag folder,
    decoded with mcap-ros2-support."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    values: dict[str, str] = {}
    for file in sorted(Path(bag).glob('*.mcap')):
        with open(file, 'rb') as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            for _, _, _, msg in reader.iter_decoded_messages(topics=['/diagnostics']):
                statuses = diagnostics_of(msg)
                if name in statuses:
                    values = statuses[name][2]
    return values
