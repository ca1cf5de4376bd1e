"""Reliability (issue 6): bad input, bad parameters, the fault service, crashes, killed bags.

The node tests start the real node processes and talk to them over DDS from the test process.
"""
from __future__ import annotations

import math
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml
from helpers import diagnostics_of, step_messages, wait_for_subscribers, wait_until
from rclpy.serialization import serialize_message

from rlfj_control.bag.reader import EXPECTED_TYPES, read_bag, read_mcap_independent
from rlfj_control.bag.reindex import reindex
from rlfj_control.bag.writer import BagWriter
from rlfj_control.core.config import node_params
from rlfj_control.core.law import make_law
from rlfj_control.core.params import RECORDER_PARAMS
from rlfj_control.core.timebase import stamp_ns
from rlfj_control.core.supervision import Rejections, StampGate, Watchdog
from rlfj_control.nodes import wire
from rlfj_control.nodes.common import STREAM_QOS
from rosgraph_msgs.msg import Clock

from conftest import CONFIG, ROOT

CONTROLLER = 'rlfj_control.nodes.controller'
PLANT = 'rlfj_sim.nodes.plant'
INJECTOR = 'rlfj_control.nodes.fault_injector'
PAPER = ['--ros-args', '--params-file', str(CONFIG / 'paper.yaml')]

DEFAULT_TOPICS = next(s.default for s in RECORDER_PARAMS if s.name == 'topics')


# --- unit: the supervision logic ----------------------------------------------------------------

def test_stamp_gate_stale_backwards_and_resend():
    g = StampGate()
    assert g.check('/a', 5) is None
    g.accept('/a', 5)
    g.accept('/b', 5)
    g.answer(5)
    assert g.check('/a', 5) is None           # the answered sample re-sent: answered again
    assert g.check('/a', 4) == 'stale'
    g.accept('/a', 8)
    assert g.check('/a', 7) == 'backwards'    # newer than answered, older than /a's newest
    assert g.check('/b', 7) is None
    g.reset()
    assert g.check('/a', 1) is None


def test_watchdog_trips_once_per_outage_and_not_after_its_own_stall():
    w = Watchdog(0.1)
    assert not w.poll(0.0)                    # disarmed before the first input
    w.feed(1.0)
    assert not w.poll(1.05)
    assert not w.poll(1.075)
    assert w.poll(1.101) and w.tripped and w.trips == 1
    assert not w.poll(1.125)                  # once per outage
    assert w.feed(1.2) and not w.tripped      # the outage ends
    w.poll(1.21)
    assert not w.poll(1.5)                    # the poll itself came late: no trip yet
    assert w.poll(1.52)


def test_rejections_count_per_reason_and_recent():
    r = Rejections()
    r.add('stale', 1.0)
    r.add('stale', 2.0)
    r.add('names', 3.0)
    assert r.counts['stale'] == 2 and r.counts['names'] == 1 and r.total == 3
    assert r.recent(7.0, 5.0) and not r.recent(8.5, 5.0)


# --- helpers -------------------------------------------------------------------------------------

class Collect:
    """Messages of a topic received by the test node, in order."""

    def __init__(self, node, msgtype, topic, qos=STREAM_QOS):
        self.msgs = []
        self.sub = node.create_subscription(msgtype, topic, self.msgs.append, qos)


def links(ns, q=1.2, dq=0.3, names=('joint1',)):
    return wire.joint_state(ns, names, [q] * len(names), [dq] * len(names), [0.0] * len(names))


def motors(ns, qm=(1.25, 1.3), dqm=(0.2, 0.4), names=('joint1_motor1', 'joint1_motor2')):
    return wire.joint_state(ns, names, qm, dqm, [0.0] * len(qm))


def wait_log(proc, pattern: str, timeout: float = 20.0) -> None:
    """Wait until the process's output (stdout or stderr, where ROS logs go) matches."""
    rx = re.compile(pattern)
    wait_until(lambda: rx.search(proc.output()) is not None or proc.proc.poll() is not None,
               timeout, what=lambda: f'{pattern!r} in\n{proc.output()[-3000:]}')
    assert rx.search(proc.output()), f'{pattern!r} not in\n{proc.output()[-3000:]}'


def finite_commands(cmds) -> bool:
    return all(np.all(np.isfinite(c.u_m1)) and np.all(np.isfinite(c.u_m2)) for c in cmds)


# --- 1. bad state messages, the watchdog ----------------------------------------------------------

def test_controller_rejects_bad_states_reports_them_and_its_watchdog(ros_node, node_process):
    from diagnostic_msgs.msg import DiagnosticArray
    from rlfj_msgs.msg import MotorCommand

    node, spin = ros_node
    ctl = node_process(CONTROLLER, PAPER + ['-p', 'watchdog_s:=0.5'])
    wait_log(ctl, 'law robust')
    pub_l = node.create_publisher(wire.JointState, wire.JOINT_STATES, STREAM_QOS)
    pub_m = node.create_publisher(wire.JointState, wire.MOTOR_STATES, STREAM_QOS)
    cmds = Collect(node, MotorCommand, wire.MOTOR_COMMANDS)
    diags = Collect(node, DiagnosticArray, '/diagnostics', 10)
    wait_for_subscribers([pub_l, pub_m])
    wait_until(lambda: cmds.sub.get_publisher_count() > 0, 20, spin, 'the command publisher')

    def sample(ns, lmsg=None, mmsg=None):
        pub_l.publish(lmsg or links(ns))
        pub_m.publish(mmsg or motors(ns))

    ms = 1_000_000
    for k in range(1, 6):
        sample(k * ms)
    sample(6 * ms, lmsg=links(6 * ms, q=math.nan))                        # non_finite
    sample(7 * ms, mmsg=motors(7 * ms, qm=(1.0, 1.0, 1.0), dqm=(0.0, 0.0, 0.0)))   # length
    sample(8 * ms, lmsg=links(8 * ms, names=('elbow',)))                   # names
    sample(9 * ms, mmsg=motors(9 * ms, qm=(1.3, 1.25), dqm=(0.4, 0.2),
                               names=('joint1_motor2', 'joint1_motor1')))  # reordered: fine
    wait_until(lambda: len(cmds.msgs) >= 6, 10, spin, 'the command answering 9 ms')
    pub_l.publish(links(3 * ms))                                           # stale
    pub_l.publish(links(11 * ms))
    pub_l.publish(links(10 * ms))                                          # backwards
    t = time.monotonic()
    while time.monotonic() - t < 0.1:     # /joint_states handled before /motor_states comes
        spin()
    pub_m.publish(motors(11 * ms, dqm=(math.inf, 0.0)))                    # non_finite
    pub_m.publish(motors(11 * ms))                                         # pairs with 11
    wait_until(lambda: len(cmds.msgs) >= 7, 10, spin, lambda: f'7 commands, {len(cmds.msgs)}')
    stamps = [stamp_ns(c.header.stamp) for c in cmds.msgs]
    assert stamps == [k * ms for k in (1, 2, 3, 4, 5, 9, 11)]
    assert finite_commands(cmds.msgs)
    # The reordered sample is answered as if in order.
    law = make_law(node_params(CONFIG / 'paper.yaml', 'controller'))
    out = law.step(0.009, np.array([1.2]), np.array([0.3]), np.array([1.25]), np.array([0.2]),
                   np.array([1.3]), np.array([0.4]))
    assert list(cmds.msgs[5].u_m1) == out.u_m[0].tolist()

    # The watchdog: nothing valid for watchdog_s -> one zero command with the last stamp.
    wait_until(lambda: len(cmds.msgs) >= 8, 5, spin, 'the watchdog zero command')
    zero = cmds.msgs[7]
    assert (zero.header.stamp.sec, zero.header.stamp.nanosec) == (0, 11 * ms)
    assert list(zero.u_m1) == [0.0] and list(zero.u_m2) == [0.0]

    def latest(pred, what):
        def ok():
            return diags.msgs and pred(diagnostics_of(diags.msgs[-1])['controller'])
        wait_until(ok, 5, spin, what)
        return diagnostics_of(diags.msgs[-1])['controller']

    level, message, values = latest(lambda d: d[2]['watchdog_tripped'] == 'true',
                                    'diagnostics reporting the watchdog')
    assert level == 2 and 'watchdog' in message and values['zero_commands'] == '1'
    # its own cost: the 7 law steps it took, timed in 1 us bins
    law_us = [float(values[f'law_step_{k}_us']) for k in ('p50', 'p99', 'max')]
    assert 0.0 < law_us[0] <= law_us[1] <= law_us[2] < 1e4, law_us
    assert {k: values[f'rejected_{k}'] for k in
            ('non_finite', 'length', 'names', 'stale', 'backwards')} == \
        {'non_finite': '2', 'length': '1', 'names': '1', 'stale': '1', 'backwards': '1'}

    # Valid states again, older than before (a restarted source): a new time base, control
    # resumes.
    sample(2 * ms)
    wait_until(lambda: len(cmds.msgs) >= 9, 5, spin, 'a command after the outage')
    assert cmds.msgs[8].header.stamp.nanosec == 2 * ms and finite_commands(cmds.msgs)
    k = [3]

    def keep_sending():                   # states while waiting (each answered): no trip
        sample(k[0] * ms)
        k[0] += 1
        spin()
    n_diag = len(diags.msgs)
    wait_until(lambda: len(diags.msgs) > n_diag + 1, 5, keep_sending, 'two diagnostics')
    level, message, values = diagnostics_of(diags.msgs[-1])['controller']
    assert values['watchdog_tripped'] == 'false' and values['watchdog_trips'] == '1'
    assert level == 1 and values['new_time_bases'] == '1'     # WARN: rejections are recent
    ctl.signal(signal.SIGINT)
    assert ctl.wait() == 0
    text = ctl.output()
    for words in ('rejected (non_finite)', 'watchdog: no valid state', 'new time base',
                  'control resumed', 'stale 1, backwards 1'):
        assert words in text, words


# --- 2. bad parameters ---------------------------------------------------------------------------

def test_bad_parameters_refused_at_start_up_with_one_line(tmp_path):
    broken = tmp_path / 'broken.yaml'
    broken.write_text('controller:\n  ros__parameters:\n    k_L: [1.0, 2.0\n')
    cases = {
        'k_eta': (CONTROLLER, ['-p', 'k_eta:=[-1.0, 5.0]'], '>'),
        'eps_L': (CONTROLLER, ['-p', 'eps_L:=0.0'], '> 0'),
        'rate_hz': (CONTROLLER, ['-p', 'rate_hz:=-5.0'], '> 0'),
        'law': (CONTROLLER, ['-p', 'law:=magic'], 'one of robust'),
        'derivative_mode': (CONTROLLER, ['-p', 'derivative_mode:=guess'], 'one of zero'),
        'uncertainty': (CONTROLLER, ['-p', 'uncertainty:=1.5'], '<= 0.95'),
        'uncertain_parameters': (CONTROLLER, ['-p', 'uncertain_parameters:=[mass]'],
                                 'each one of link_mass_kg'),
        'k_L': (CONTROLLER, ['-p', 'k_L:=110'], 'floating-point'),
        'watchdog_s': (CONTROLLER, ['-p', 'watchdog_s:=0.0'], '> 0'),
        'command_timeout_s': (PLANT, ['-p', 'command_timeout_s:=-1.0'], '>= 0'),
        str(broken): (CONTROLLER, ['--params-file', str(broken)], 'not valid YAML at line'),
        'missing.yaml': (CONTROLLER, ['--params-file', str(tmp_path / 'missing.yaml')],
                         'cannot read'),
    }
    from helpers import child_env
    procs = {name: subprocess.Popen([sys.executable, '-m', module, '--ros-args', *args],
                                    cwd=ROOT, env=child_env(), stdout=subprocess.PIPE,
                                    stderr=subprocess.PIPE, text=True)
             for name, (module, args, _) in cases.items()}
    try:
        for name, proc in procs.items():
            out, err = proc.communicate(timeout=60)
            lines = [line for line in err.splitlines() if line.strip()]
            assert proc.returncode == 2, (name, out, err)
            assert len(lines) == 1 and lines[0].startswith('[ERROR] bad parameter: '), (name, err)
            assert name in lines[0] and cases[name][2] in lines[0], (name, lines[0])
    finally:        # a node that did not exit must not load the rest of the run
        for proc in procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait()


def lockstep_plant_config(tmp_path, controller: dict | None = None, **plant) -> str:
    data = yaml.safe_load((CONFIG / 'paper.yaml').read_text())
    data['plant']['ros__parameters'].update(plant)
    data['controller']['ros__parameters'].update(controller or {})
    path = tmp_path / 'plant.yaml'
    path.write_text(yaml.safe_dump(data))
    return str(path)


def test_run_time_parameter_change_over_dds_takes_effect_between_two_steps(
        tmp_path, ros_node, node_process):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    from rlfj_msgs.msg import MotorCommand

    node, spin = ros_node
    # The recorder takes every sample (it reads its queues in bulk): the test node's own
    # subscriptions, one callback per message, fall behind the lockstep loop and keep only
    # windows of each topic. The test node counts commands, to know when to act.
    bag = tmp_path / 'bag'
    cmds = Collect(node, MotorCommand, wire.MOTOR_COMMANDS)
    # the switch itself: no fade of the step it makes (change_fade_s; tested in test_nodes.py)
    config = lockstep_plant_config(tmp_path, {'change_fade_s': 0.0}, duration_s=0.0,
                                   start_subscribers=2)
    rec = node_process('rlfj_control.nodes.recorder', ['--ros-args', '-p', f'bag_path:={bag}'])
    rec.wait_for_line('recording')
    ctl = node_process(CONTROLLER, ['--ros-args', '--params-file', config])
    # the bag holds the old law's commands only if the recorder's /motor_commands is matched
    # before the run starts (as bringup waits for it)
    rec.wait_for_line(r'matched publishers of: .*/motor_commands', timeout=30)
    plant = node_process(PLANT, ['--ros-args', '--params-file', config])
    wait_log(plant, 'starting at t = 0', timeout=30)
    client = node.create_client(SetParameters, '/controller/set_parameters')
    assert client.wait_for_service(timeout_sec=20)

    def set_k_L(value):
        req = SetParameters.Request(parameters=[Parameter(
            name='k_L', value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                             double_value=value))])
        future = client.call_async(req)
        wait_until(future.done, 10, spin, 'the set_parameters answer')
        return future.result().results[0]

    wait_until(lambda: len(cmds.msgs) > 300, 20, spin, '300 commands')
    bad = set_k_L(-3.0)
    assert not bad.successful and "'k_L'" in bad.reason and '> 0' in bad.reason
    ok = set_k_L(20.0)
    assert ok.successful
    n = len(cmds.msgs)
    wait_until(lambda: len(cmds.msgs) > n + 300, 20, spin, '300 more commands')
    plant.signal(signal.SIGINT)
    plant.wait()
    ctl.signal(signal.SIGINT)
    ctl.wait()
    rec.signal(signal.SIGINT)
    rec.wait()
    # Every command is the law of one parameter set or the other, applied to the state it
    # answers, and the switch happens once, between two samples.
    p = node_params(config, 'controller')
    old, new = make_law(p), make_law({**p, 'k_L': 20.0})
    data = read_bag(bag, require=('/joint_states', '/motor_states', '/motor_commands'))
    js, ms, mc = data.joint_states, data.motor_states, data.motor_commands
    at = {int(round(s * 1e9)): k for k, s in enumerate(js.stamp)}
    assert np.array_equal(np.round(ms.stamp * 1e9), np.round(js.stamp * 1e9))
    which = []
    answered = set()
    for c in range(len(mc.stamp)):
        ns = int(round(mc.stamp[c] * 1e9))
        got = (mc.u_m1[c].tolist(), mc.u_m2[c].tolist())
        if ns in answered and not any(got[0]) and not any(got[1]):
            continue          # a watchdog zero (a stall of the loaded machine); lockstep ignores it
        answered.add(ns)
        if ns < 10_000_000:
            continue          # the start (zero errors): both laws give (nearly) the same torque
        k = at[ns]
        qm, dqm = ms.position[k], ms.velocity[k]
        args = (ns / 1e9, js.position[k], js.velocity[k], qm[:1], dqm[:1], qm[1:], dqm[1:])
        u_old, u_new = old.step(*args).u_m, new.step(*args).u_m
        match_old = got == (u_old[0].tolist(), u_old[1].tolist())
        match_new = got == (u_new[0].tolist(), u_new[1].tolist())
        assert match_old or match_new, (ns, got, u_old, u_new)
        which.append('o' if match_old and not match_new else 'n' if match_new else '=')
    trace = ''.join(w for w in which if w != '=')
    assert trace.count('o') > 100 and trace.count('n') > 100
    assert trace == 'o' * trace.count('o') + 'n' * trace.count('n')     # one switch


# --- 3. the fault service ------------------------------------------------------------------------

def test_fault_service_double_failure_both_actuators_and_restore(tmp_path, ros_node,
                                                                 node_process):
    from diagnostic_msgs.msg import DiagnosticArray
    from rlfj_msgs.msg import FaultEvent, MotorCommand
    from rlfj_msgs.srv import ActuatorFault

    from rlfj_control.nodes.common import EVENT_QOS

    node, spin = ros_node
    config = lockstep_plant_config(tmp_path, duration_s=0.0, start_subscribers=1)
    Collect(node, Clock, wire.CLOCK)      # the plant starts once /clock has a reader too
    mstates = Collect(node, wire.JointState, wire.MOTOR_STATES)
    cmds = Collect(node, MotorCommand, wire.MOTOR_COMMANDS)
    events = Collect(node, FaultEvent, wire.FAULT_EVENTS, EVENT_QOS)
    diags = Collect(node, DiagnosticArray, '/diagnostics', 10)
    node_process(CONTROLLER, ['--ros-args', '--params-file', config])
    node_process(INJECTOR, ['--ros-args', '--params-file', config])
    plant = node_process(PLANT, ['--ros-args', '--params-file', config])
    wait_log(plant, 'starting at t = 0', timeout=30)
    fail = node.create_client(ActuatorFault, '/fail_actuator')
    restore = node.create_client(ActuatorFault, '/restore_actuator')
    assert fail.wait_for_service(timeout_sec=20) and restore.wait_for_service(timeout_sec=20)

    def call(client, joint='joint1', actuator=2):
        future = client.call_async(ActuatorFault.Request(joint=joint, actuator=actuator,
                                                         at_time_s=0.0))
        wait_until(future.done, 10, spin, 'the service answer')
        return future.result()

    def effort_after(k):
        """The motor efforts of the states stamped after the k-th fault event took effect
        (by stamp: this process may still be taking states published before it)."""
        since = stamp_ns(events.msgs[k - 1].header.stamp)
        after = lambda: [m for m in mstates.msgs if stamp_ns(m.header.stamp) > since]  # noqa
        wait_until(lambda: len(after()) > 50, 20, spin, '50 states after the event')
        return np.array([m.effort for m in after()[1:]])

    res = call(fail, joint='elbow')
    assert not res.success and 'unknown joint' in res.message
    res = call(fail, actuator=0)
    assert not res.success and 'actuator 0' in res.message
    assert call(fail).success
    wait_until(lambda: len(events.msgs) == 1, 10, spin, 'the FAILED event')
    res = call(fail)                                      # again: harmless
    assert res.success and 'already failed' in res.message
    wait_until(lambda: len(events.msgs) == 2, 10, spin, 'the second event')
    assert np.all(effort_after(2)[:, 1] == 0.0)
    res = call(fail, actuator=1)
    assert res.success and 'BOTH actuators of joint1' in res.message
    wait_until(lambda: len(events.msgs) == 3, 10, spin, 'the third event')
    e = effort_after(3)
    assert np.all(e == 0.0)                               # no torque on the joint
    n = len(cmds.msgs)
    wait_until(lambda: len(cmds.msgs) > n + 100, 20, spin, 'commands with both failed')
    assert finite_commands(cmds.msgs)

    def actuators():
        return diagnostics_of(diags.msgs[-1]).get('plant: actuators') if diags.msgs else None
    wait_until(lambda: actuators() and actuators()[0] == 2, 5, spin, 'ERROR on /diagnostics')
    assert 'both actuators failed' in actuators()[1] and 'BOTH' in actuators()[2]['joint1']
    assert call(restore, actuator=1).success and call(restore).success
    wait_until(lambda: len(events.msgs) == 5, 10, spin, 'the RESTORED events')
    e = effort_after(5)
    assert np.count_nonzero(e[:, 0]) == len(e) and np.count_nonzero(e[:, 1]) == len(e)
    wait_until(lambda: actuators() and actuators()[0] == 0, 5, spin, 'OK on /diagnostics')
    assert 'BOTH actuators of this joint are failed' in plant.output()


# --- 4. crashes ------------------------------------------------------------------------------

#: The environment of node processes that talk to a successor of a SIGKILLed one: Fast DDS over
#: UDP only. With its default shared-memory transport (Fast DDS 2.14.5 here), a controller
#: started after one was SIGKILLed got no state for 60 s, in 1 of 5 runs of this file beside 2
#: busy loops. It logged its start-up, the plant published on (this test's node took 28667 of
#: its states meanwhile), and no command came. This is the middleware's failure, not the
#: nodes': Fast DDS's own issues on SIGKILLed participants and shared memory, e.g.
#: eProsima/Fast-DDS#3759 and #5469. README, "Reliability", tells users the same.
UDP_ONLY = {'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4'}


def running_loop(tmp_path, node_process, spin, mode: str, cmds: Collect,
                 env: dict[str, str] | None = None):
    """A controller and a plant of paper.yaml in ``mode``, running on (no duration), past the
    first 300 commands that ``cmds`` (the test node's) took: (controller, plant, their args);
    ``env``: added to the nodes' environment."""
    config = lockstep_plant_config(tmp_path, duration_s=0.0, mode=mode, start_subscribers=1)
    args = ['--ros-args', '--params-file', config]
    ctl = node_process(CONTROLLER, args, env=env)
    plant = node_process(PLANT, args, env=env)
    wait_log(plant, 'starting at t = 0', timeout=30)
    wait_until(lambda: len(cmds.msgs) > 300, 20, spin, '300 commands')
    return ctl, plant, args


@pytest.mark.parametrize('mode', ['realtime', 'lockstep'])
def test_ctrl_c_of_the_controller_alone_stops_it_while_the_plant_runs_on(
        tmp_path, ros_node, node_process, mode):
    """A user's Ctrl-C of the controller alone (ros2 run) while the plant streams on: the
    controller answers what its queues held (at most 2 x (20 + 1) state messages) and exits with
    status 0, instead of following the stream for DRAIN_LIMIT_S (10 s; it took 11.6 s). What
    is left of the exit is the wait for its readers' acknowledgements (ACK_TIMEOUT_S, 5 s at
    most; 0.2-2.7 s measured, Fast DDS's heartbeats)."""
    from rlfj_msgs.msg import MotorCommand

    from rlfj_control.nodes.common import ACK_TIMEOUT_S

    node, spin = ros_node
    cmds = Collect(node, MotorCommand, wire.MOTOR_COMMANDS)
    ctl, plant, _ = running_loop(tmp_path, node_process, spin, mode, cmds)
    asked = time.monotonic()
    ctl.proc.send_signal(signal.SIGINT)
    assert ctl.wait(timeout=30) == 0, ctl.output()[-3000:]
    took = time.monotonic() - asked
    taken = re.search(r'stopping: took (\d+) message\(s\) already on their way \(at most 42\)',
                      ctl.output())
    assert taken and int(taken.group(1)) <= 42, ctl.output()[-3000:]
    assert took < ACK_TIMEOUT_S + 3.0, f'{took:.1f} s to stop\n{ctl.output()[-3000:]}'
    assert plant.proc.poll() is None                       # the plant ran on throughout


def test_controller_and_plant_killed_and_restarted_in_realtime(tmp_path, ros_node,
                                                               node_process):
    """The nodes run over UDP only (UDP_ONLY: Fast DDS's shared memory can leave the successor
    of a SIGKILLed node deaf); this test's node keeps the default transports."""
    from rlfj_msgs.msg import MotorCommand

    node, spin = ros_node
    mstates = Collect(node, wire.JointState, wire.MOTOR_STATES)
    cmds = Collect(node, MotorCommand, wire.MOTOR_COMMANDS)
    ctl, plant, args = running_loop(tmp_path, node_process, spin, 'realtime', cmds, UDP_ONLY)

    # The controller dies: the plant keeps integrating, with zero torque after its timeout.
    ctl.proc.kill()
    ctl.wait()
    wait_log(plant, 'no command for .* applying zero torque', timeout=10)
    for _ in range(20):
        spin()
    n_cmd, n_states = len(cmds.msgs), len(mstates.msgs)
    time.sleep(0.5)
    ctl2 = node_process(CONTROLLER, args, env=UDP_ONLY)

    def restart() -> str:              # what each side did, should the plant not see it
        return (f'plant:\n{plant.output()[-3000:]}\n--- the new controller:\n'
                f'{ctl2.output()[-3000:]}\n--- this node took {len(mstates.msgs) - n_states} '
                f'motor states and {len(cmds.msgs) - n_cmd} commands since the restart')
    wait_until(lambda: 'torque resumed' in plant.output(), 60, spin, restart)
    assert re.search('commands again at .* torque resumed', plant.output()), restart()
    wait_until(lambda: len(cmds.msgs) > n_cmd + 300, 20, spin, 'commands of the new controller')

    def stamp(m):
        return stamp_ns(m.header.stamp) * 1e-9
    resumed_at = stamp(cmds.msgs[-1])
    wait_until(lambda: mstates.msgs and stamp(mstates.msgs[-1]) > resumed_at + 1.0, 20, spin,
               'states 1 s into the new controller')
    stamps = np.array([stamp(m) for m in mstates.msgs])
    efforts = np.array([m.effort for m in mstates.msgs])
    assert np.all(np.diff(stamps) > 0)                    # time went on throughout
    # The outage: the longest run of samples with zero torque on both actuators (judged from
    # the plant's states, not from when this process happened to take the commands). On a
    # loaded machine the realtime plant runs slower than the wall clock, so the outage (the
    # 0.5 s pause and the new controller's start-up, less the 0.1 s timeout) is counted in
    # samples: at least 30 even for a plant far behind real time.
    zero = np.all(efforts == 0.0, axis=1).astype(int)
    edges = np.flatnonzero(np.diff(np.concatenate(([0], zero, [0]))))
    runs = edges.reshape(-1, 2)
    start, end = runs[np.argmax(runs[:, 1] - runs[:, 0])]
    assert end - start >= 30
    # Torque is back (on this loaded 2-core machine the new controller may still miss the
    # plant's timeout now and then, each logged; the end of the window has torque).
    after = efforts[end:]
    assert np.all(np.isfinite(after)) and np.count_nonzero(after[-100:]) == after[-100:].size
    assert finite_commands(cmds.msgs)
    assert all(np.all(np.isfinite(m.position)) for m in mstates.msgs)

    # The plant dies: the controller's watchdog commands zero torque once; a new plant (its
    # clock starts again at 0) is controlled from its first sample on. This node stops taking
    # the states first: at 1 kHz on each topic its one-callback-per-message spin falls behind
    # on a loaded machine, and the zero command would wait behind a backlog of both topics.
    node.destroy_subscription(mstates.sub)
    n_cmd = len(cmds.msgs)
    plant.proc.kill()
    plant.wait()
    wait_log(ctl2, 'watchdog: no valid state', timeout=10)
    wait_until(lambda: any(list(c.u_m1) == [0.0] and list(c.u_m2) == [0.0]
                           for c in cmds.msgs[n_cmd:]), 15, spin, 'the zero command')
    n_cmd = len(cmds.msgs)
    wait_log(node_process(PLANT, args, env=UDP_ONLY), 'starting at t = 0', timeout=30)
    wait_until(lambda: len(cmds.msgs) > n_cmd + 200, 20, spin, 'commands for the new plant')
    first = cmds.msgs[n_cmd]
    assert first.header.stamp.sec == 0 and finite_commands(cmds.msgs)
    wait_log(ctl2, 'new time base', timeout=5)


def test_recorder_killed_bag_recovered_up_to_its_last_chunk(tmp_path, ros_node, node_process):
    node, spin = ros_node
    bag = tmp_path / 'bag'
    pubs = {t: node.create_publisher(type(m), t, STREAM_QOS) for t, m in step_messages(0)}
    rec = node_process('rlfj_control.nodes.recorder',
                       ['--ros-args', '-p', f'bag_path:={bag}'])
    rec.wait_for_line(f'recording {len(DEFAULT_TOPICS)} topics')  # stdout
    wait_for_subscribers(list(pubs.values()))
    n = 400
    for i in range(n):
        for topic, msg in step_messages(i):
            pubs[topic].publish(msg)
        time.sleep(0.0005)
    from test_bag import messages_on_disk
    wait_until(lambda: messages_on_disk(bag / 'bag.mcap') == 5 * n, 15, spin,
               'every message on disk')
    rec.proc.kill()                                       # SIGKILL: no close, no metadata
    rec.wait()
    assert not (bag / 'metadata.yaml').exists()
    proc = subprocess.run([sys.executable, '-m', 'rlfj_control.bag.reindex', str(bag)],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    assert f'recovered {5 * n} messages' in proc.stdout
    data = read_bag(bag, require=('/joint_states', '/motor_commands'))
    assert data.counts['/joint_states'] == n
    from helpers import check_step_values
    check_step_values(data, n)
    assert read_mcap_independent(bag) == {t: n for t, _ in step_messages(0)}


def test_reindex_reads_up_to_the_last_complete_chunk(tmp_path):
    bag = tmp_path / 'bag'
    writer = BagWriter(bag, chunk_bytes=4096)
    for topic, _ in step_messages(0):
        writer.add_topic(topic, EXPECTED_TYPES[topic], [STREAM_QOS])
    for i in range(300):
        for topic, msg in step_messages(i):
            writer.write(topic, serialize_message(msg), 1000 + i)
    writer.flush()
    mcap = writer.mcap_path
    data = mcap.read_bytes()
    mcap.write_bytes(data[:len(data) - 1000])             # killed inside the last chunk
    result = reindex(bag)
    assert result.stopped                                  # it met the truncated chunk
    counts = read_mcap_independent(bag)
    n = counts['/joint_states']
    assert 0 < n < 300 and sum(counts.values()) < 5 * 300
    back = read_bag(bag)
    assert back.counts == counts
    # What is recovered is the start of the run, in order, values intact.
    assert np.allclose(back.joint_states.stamp[: min(counts.values())],
                       np.arange(min(counts.values())) * 1e-3, rtol=0, atol=1e-12)
    assert (mcap.parent / (mcap.name + '.unindexed')).exists()
    with pytest.raises(Exception, match='nothing to recover'):
        reindex(bag)


@pytest.mark.parametrize('variable, value, line', [
    ('RLFJ_EXECUTOR', 'fast', "executor 'fast': expected one of single, events"),
    ('RLFJ_WAIT', 'spin', "wait 'spin': expected one of poll, block"),
])
def test_unknown_executor_or_wait_in_the_environment_is_one_line_not_a_traceback(
        variable, value, line):
    from helpers import child_env
    proc = subprocess.run([sys.executable, '-m', CONTROLLER, '--ros-args', '--params-file',
                           str(CONFIG / 'tuned.yaml')], cwd=ROOT,
                          env=child_env({variable: value}), capture_output=True,
                          text=True, timeout=60)
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode == 2, proc.stderr
    assert lines == [f'[ERROR] environment variable {variable}: {line}'], proc.stderr


def test_plant_waits_for_the_fault_publisher_and_takes_its_earlier_request(
        tmp_path, ros_node, node_process):
    """start_fault_publishers = 1 (bringup's): a request made before the plant matched the
    fault injector is not lost, because sample 0 waits for that match (the flake this fixes:
    a scheduled failure that the plant never saw on a loaded machine)."""
    from rlfj_msgs.msg import FaultEvent
    from rlfj_control.core.timebase import set_stamp
    from rlfj_control.nodes.common import EVENT_QOS

    node, spin = ros_node
    states = Collect(node, wire.JointState, wire.JOINT_STATES)
    Collect(node, wire.JointState, wire.MOTOR_STATES)
    Collect(node, Clock, wire.CLOCK)
    events = Collect(node, FaultEvent, wire.FAULT_EVENTS, EVENT_QOS)
    config = lockstep_plant_config(tmp_path, duration_s=0.5, start_subscribers=2,
                                   start_fault_publishers=1)
    node_process(CONTROLLER, ['--ros-args', '--params-file', config])
    plant = node_process(PLANT, ['--ros-args', '--params-file', config])
    wait_log(plant, 'waiting for 2 subscriber', timeout=30)
    t_end = time.monotonic() + 3.0
    while time.monotonic() < t_end:
        spin()
    assert states.msgs == [] and 'starting at t = 0' not in plant.output()
    pub = node.create_publisher(FaultEvent, wire.FAULT_REQUESTS, EVENT_QOS)
    req = FaultEvent(joint='joint1', actuator=2, kind=FaultEvent.FAILED, source='test')
    set_stamp(req.header.stamp, 200_000_000)
    pub.publish(req)
    wait_log(plant, 'starting at t = 0', timeout=30)
    wait_until(lambda: events.msgs, 30, spin, 'the FAILED event')
    assert [(stamp_ns(e.header.stamp), e.joint, e.actuator, e.kind) for e in events.msgs] == \
        [(200_000_000, 'joint1', 2, FaultEvent.FAILED)]
