"""Node logic, in-process with real rclpy: message checks, pairing, services, parameters."""
from __future__ import annotations

import math
import subprocess
import sys
from functools import partial

import numpy as np
import pytest
import rclpy
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from rlfj_control.core.config import node_params
from rlfj_control.core.law import RobustLaw, make_law
from rlfj_control.core.transfer import CommandFade
from rlfj_control.nodes import wire
from rlfj_control.nodes.controller import LAW_COST_SAMPLES, ControllerNode
from rlfj_control.nodes.fault_injector import (FaultInjectorNode, parse_schedule_entry,
                                               request_problem)
from rlfj_control.core.params import ParameterError
from rlfj_msgs.srv import ActuatorFault

from conftest import CONFIG
from helpers import child_env, status_values

# No rclpy signal handlers in pytest's process (as conftest's ros_node): they would outlive the
# test, and a worker process forked later (rlfj_sim.pool) would inherit a SIGTERM that does not
# stop it.
NO_HANDLERS = SignalHandlerOptions.NO


@pytest.fixture
def ros():
    rclpy.init(args=['--ros-args', '--params-file', str(CONFIG / 'paper.yaml')],
               signal_handler_options=NO_HANDLERS)
    yield
    rclpy.try_shutdown()


@pytest.fixture
def controller(ros):
    node = ControllerNode()
    yield node
    node.destroy_node()


def links(ns, q=1.2, dq=0.3, names=('joint1',)):
    return wire.joint_state(ns, names, [q], [dq], [0.0])


def motors(ns, qm=(1.25, 1.3), dqm=(0.2, 0.4), names=('joint1_motor1', 'joint1_motor2')):
    return wire.joint_state(ns, names, qm, dqm, [0.0, 0.0])


def test_controller_pairs_by_stamp_and_answers_with_the_core_law(controller):
    controller.on_links(links(5_000_000))
    assert controller.samples == 0                       # half a snapshot: no command yet
    controller.on_motors(motors(4_000_000))              # another sample's half: no pair
    assert controller.samples == 0
    controller.on_motors(motors(5_000_000))
    assert controller.samples == 1
    ns, cmd, state = controller._last
    assert ns == 5_000_000 and (cmd.header.stamp.sec, cmd.header.stamp.nanosec) == (0, 5_000_000)
    law = RobustLaw.from_params(node_params(CONFIG / 'paper.yaml', 'controller'))
    out = law.step(0.005, np.array([1.2]), np.array([0.3]), np.array([1.25]), np.array([0.2]),
                   np.array([1.3]), np.array([0.4]))
    assert cmd.u_m1.tolist() == out.u_m[0].tolist() and cmd.u_m2.tolist() == out.u_m[1].tolist()
    assert state.e_l.tolist() == out.e_L.tolist() and state.x_norm == out.x_norm
    assert controller._links == {} and controller._motors == {}   # the stale half is dropped


def test_controller_accepts_reordered_motor_names(controller):
    controller.on_links(links(2_000_000))
    controller.on_motors(motors(2_000_000, qm=(1.3, 1.25), dqm=(0.4, 0.2),
                                names=('joint1_motor2', 'joint1_motor1')))
    assert controller.rejected == 0 and controller.samples == 1
    reordered = controller._last[1].u_m1.tolist()
    law = RobustLaw.from_params(node_params(CONFIG / 'paper.yaml', 'controller'))
    out = law.step(0.002, np.array([1.2]), np.array([0.3]), np.array([1.25]), np.array([0.2]),
                   np.array([1.3]), np.array([0.4]))
    assert reordered == out.u_m[0].tolist()


@pytest.mark.parametrize('bad', [
    lambda: links(1, q=math.nan), lambda: links(1, dq=math.inf), lambda: links(1, names=('j9',)),
    lambda: wire.joint_state(1, ['joint1'], [1.0, 2.0], [0.0, 0.0], [0, 0]),
])
def test_controller_rejects_and_counts_bad_link_states(controller, bad):
    controller.on_links(bad())
    controller.on_motors(motors(1))
    assert controller.rejected == 1 and controller.samples == 0


def test_controller_answers_a_resent_sample_with_the_same_command(controller):
    for _ in range(2):
        controller.on_links(links(7_000_000))
        controller.on_motors(motors(7_000_000))
    assert controller.samples == 1        # computed once, published twice


def test_controller_parameter_change_is_validated_and_applied_between_samples(controller):
    bad = controller.set_parameters([Parameter('k_L', value=-3.0)])[0]
    assert not bad.successful and "'k_L'" in bad.reason and '> 0' in bad.reason
    ok = controller.set_parameters([Parameter('k_L', value=20.0)])[0]
    assert ok.successful
    assert controller.law.gains.k_L == 110.0      # not inside the current sample
    controller.on_links(links(1_000_000))
    controller.on_motors(motors(1_000_000))
    assert controller.law.gains.k_L == 20.0


def controller_of(config: str):
    """A controller node of the params file ``config`` (fixtures yield from it)."""
    rclpy.init(args=['--ros-args', '--params-file', str(CONFIG / config)],
               signal_handler_options=NO_HANDLERS)
    node = ControllerNode()
    yield node
    node.destroy_node()
    rclpy.try_shutdown()


@pytest.fixture
def robust_controller():
    yield from controller_of('robust.yaml')


def test_controller_reports_the_link_length_it_measured(robust_controller):
    """robust.yaml (identify_link_length): two samples of a link of 0.7 m falling from zero
    windup, ddq = -(g / L) sin q; /diagnostics reports the length measured even though it lies
    outside the plans by length (the law keeps its config)."""
    node, q, dt = robust_controller, 1.2, 1e-3

    def measured():
        return float(status_values(node.diagnostics(0.0))['measured_link_length_m'])
    assert measured() == -1.0
    for k, dq in enumerate((0.0, -9.8 / 0.7 * math.sin(q) * dt)):
        node.on_links(links(k * 1_000_000, q=q, dq=dq))
        node.on_motors(motors(k * 1_000_000, qm=(q, q), dqm=(dq, dq)))
    assert node.samples == 2 and node.law.identified_length_m is None
    assert measured() == pytest.approx(0.7, 1e-5)


@pytest.fixture
def tuned_controller():
    yield from controller_of('tuned.yaml')


def _sample(node, k: int) -> tuple:
    """Sample k (1 ms apart) of a made-up motion sent to ``node``: (t [s], the six states)."""
    ns, q, dq = k * 1_000_000, 1.5708 + 1e-3 * k, 1.0 - 1e-2 * k
    node.on_links(links(ns, q=q, dq=dq))
    node.on_motors(motors(ns, qm=(q + 0.01 * k, q + 0.012 * k), dqm=(dq + 0.1, dq + 0.12)))
    return ns / 1e9, tuple(np.array([x]) for x in (q, dq, q + 0.01 * k, dq + 0.1,
                                                   q + 0.012 * k, dq + 0.12))


def test_controller_parameter_change_continues_the_run_and_fades_the_step(tuned_controller):
    """tuned.yaml ('model' derivatives, a start-up reference planned at the first sample): after
    a gain change the command is the core law's with the new gains continuing the old law's
    run (make_law(..., previous=)), not a new start-up from that sample, plus the step of the
    change faded out over change_fade_s (CommandFade): at the change the old law's command."""
    node = tuned_controller
    p = node_params(CONFIG / 'tuned.yaml', 'controller')
    old = make_law(p)
    sample = partial(_sample, node)
    for k in (0, 1):
        t, x = sample(k)
        old.step(t, *x)
    assert node.set_parameters([Parameter('k_L', value=100.0)])[0].successful
    new_p = {**p, 'k_L': 100.0}
    continued, fresh = make_law(new_p, previous=old), make_law(new_p)
    fade = CommandFade(old, p['change_fade_s'], continued.command_limit)
    for k in (2, 3, 40, 150):
        t, x = sample(k)
        expected = fade.apply(t, x, continued.step(t, *x)).u_m[0].tolist()
        assert node._last[1].u_m1.tolist() == expected, k
        if k == 2:
            u_fresh = fresh.step(t, *x).u_m[0].tolist()
            assert abs(expected[0] - u_fresh[0]) > 1e-3              # a new start-up differs
    assert node.law.gains.k_L == 100.0 and node.law._t0 == 0.0     # the run of t = 0 goes on
    assert fade.done and node.changes.fade is None                  # faded out after 0.1 s


def test_controller_sends_a_model_change_in_steps(tuned_controller):
    """tuned.yaml ('model' mode): a change of the link mass reaches the law in 100 steps, one
    at the first sample 10 ms after the last, over model_change_ramp_s (1 s); a gain changed
    with it comes at once (core/transfer.py, ModelRamp)."""
    node = tuned_controller
    for k in (0, 1):
        _sample(node, k)
    assert node.set_parameters([Parameter('link_mass_kg', value=[1.5]),
                                Parameter('k_L', value=100.0)])[0].successful
    masses = []
    for k in range(2, 1010):
        _sample(node, k)
        masses.append(node.law.params['link_mass_kg'][0])
    assert node.law.gains.k_L == 100.0 and node.law.continues_run
    assert masses[0] == pytest.approx(1.005) and masses[9] == masses[0]
    assert masses[10] == pytest.approx(1.01) and masses[500] == pytest.approx(1.255)
    assert masses[-1] == 1.5 and node.changes.ramp is None
    assert len(set(masses)) == 100
    assert node.law_time.count == 1008       # the law's step timed over the whole ramp


def test_the_change_cost_benchmark_counts_the_ramp_s_builds():
    """benchmarks/param_change_cost.py, 60 samples: the change at sample 30 comes into use at
    30, 40 and 50 (the ramp's steps 10 ms apart); its first law is built in the parameter
    call, the next ones after the commands of samples 30, 40 and 50, none on the sample path."""
    done = subprocess.run([sys.executable, str(CONFIG.parent / 'benchmarks' /
                                               'param_change_cost.py'), '--samples', '60'],
                          capture_output=True, text=True, env=child_env(), timeout=120)
    assert done.returncode == 0, done.stderr
    out = done.stdout
    assert 'command out, before the change' in out and 'whole callback' in out, out
    assert 'a change or a ramp step in use: 3, at 30..50' in out, out
    assert 'law builds, parameter call:  1, at 30..30' in out, out
    assert 'law builds, between samples: 3, at 30..50' in out, out
    assert 'law builds, sample path:     none' in out, out


def test_schedule_entries():
    assert parse_schedule_entry('fail joint1 2 3.0', ['joint1']) == (True, 'joint1', 2, 3.0)
    assert parse_schedule_entry('restore joint1 1 5', ['joint1']) == (False, 'joint1', 1, 5.0)
    for bad, words in (('fail joint1 2', 'is not'), ('break joint1 2 3', 'fail or restore'),
                       ('fail joint7 2 3', 'unknown joint'), ('fail joint1 3 3', 'actuator')):
        with pytest.raises(ParameterError, match=words):
            parse_schedule_entry(bad, ['joint1'])
    assert request_problem('joint1', 2, ['joint1']) == ''


def test_fault_service_over_dds(ros):
    injector = FaultInjectorNode()
    client_node = rclpy.create_node('test_client')
    executor = rclpy.executors.SingleThreadedExecutor()
    executor.add_node(injector)
    executor.add_node(client_node)
    fail = client_node.create_client(ActuatorFault, '/fail_actuator')
    restore = client_node.create_client(ActuatorFault, '/restore_actuator')
    assert fail.wait_for_service(timeout_sec=10.0)

    def call(client, **req):
        future = client.call_async(ActuatorFault.Request(**req))
        executor.spin_until_future_complete(future, timeout_sec=10.0)
        return future.result()

    res = call(fail, joint='elbow', actuator=2, at_time_s=0.0)
    assert not res.success and 'unknown joint' in res.message and 'joint1' in res.message
    res = call(fail, joint='joint1', actuator=3, at_time_s=0.0)
    assert not res.success and 'actuator 3' in res.message
    res = call(fail, joint='joint1', actuator=2, at_time_s=3.0)
    assert res.success and 'requested' in res.message
    res = call(restore, joint='joint1', actuator=2, at_time_s=0.0)
    assert res.success and 'not failed' in res.message    # no plant announced the failure
    injector.destroy_node()
    client_node.destroy_node()


def test_controller_warns_when_its_law_is_too_slow_for_its_rate(controller):
    """The law's own timing against the period, after LAW_COST_SAMPLES steps: the paper's law
    (some 20 us a step) at 1 kHz is fine; the same law at 1 MHz (a 1 us period) is not, and the
    warning says by how much and what to change."""
    def answer(ks):
        for k in ks:
            controller.on_links(links(k * 1_000_000))
            controller.on_motors(motors(k * 1_000_000))

    answer(range(1, LAW_COST_SAMPLES))
    assert controller.law_cost_warning() is None          # not judged yet
    answer([LAW_COST_SAMPLES])
    assert controller.law_cost_warning() is None, controller.law_step_us()
    controller.set_parameters([Parameter('rate_hz', value=1e6)])
    answer(range(LAW_COST_SAMPLES + 1, 2 * LAW_COST_SAMPLES))
    assert controller.law_cost_warning() is None          # a new law: timed afresh
    answer([2 * LAW_COST_SAMPLES])
    warning = controller.law_cost_warning()
    assert warning is not None and f'p99 of {LAW_COST_SAMPLES} steps' in warning
    assert 'period of rate_hz 1e+06' in warning and 'core.sampled' in warning


def test_controller_warns_at_start_up_when_gains_cannot_be_realised_at_its_rate():
    """paper.yaml at 1 kHz: the boundary-layer slopes are far beyond the sample rate."""
    import signal
    import subprocess
    import time

    from conftest import executable
    proc = subprocess.Popen([executable('controller'), '--ros-args', '--params-file',
                             str(CONFIG / 'paper.yaml')], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        lines = []
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            lines.append(line)
            if 'law robust' in line:           # logged right after the warnings
                break
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=30)
    text = ''.join(lines)
    assert 'suggest eps_L >=' in text and 'suggest eps_pi[0] >=' in text
