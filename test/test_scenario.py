"""The paper's scenario end to end: real node processes over DDS, recorded, in lockstep.

bringup starts the recorder, controller, fault injector and plant as separate processes, fails
actuator 2 at t = 3 s through the /fail_actuator service and stops everything; these tests
read the bag it leaves. Run twice, the two bags must hold identical state traces, and both
must match the offline simulation of the same core law and plant.
"""
from __future__ import annotations

import numpy as np
import pytest

from rlfj_control.bag.reader import FAILED, read_bag, read_mcap_independent
from rlfj_control.core.config import node_params
from rlfj_sim.offline import lockstep, paper_failure, parse_fault, setup, simulate

from conftest import CONFIG, executable, run_command
from helpers import last_diagnostics

RUN_S = 5.0             # the paper.yaml runs: actuator 2 fails at 3 s, 2 s after it (CI time)
STEPS = 5_000           # RUN_S at 1 ms
TOPICS = ('/joint_states', '/motor_states', '/motor_commands', '/controller_state',
          '/fault_requests', '/fault_events', '/clock')


def shortened(config: str, seconds: float, folder):
    """A copy of config/``config`` in ``folder`` whose run lasts ``seconds`` (the configs run
    10 s; the figures over [4, 10] s are check_issue3's, the ROS-equals-offline runs here need
    the failure at 3 s and a second or two after it)."""
    text = (CONFIG / config).read_text()
    assert text.count('duration_s: 10.0') == 1
    path = folder / f'{config[:-5]}_{seconds:g}s.yaml'
    path.write_text(text.replace('duration_s: 10.0', f'duration_s: {seconds!r}'))
    return path


def run_bringup(tmp_path_factory, name):
    folder = tmp_path_factory.mktemp(name)
    bag = folder / 'bag'
    proc = run_command([executable('bringup'), '--bag', str(bag), '--params-file',
                        str(shortened('paper.yaml', RUN_S, folder)), '--fail', 'joint1:2@3.0'],
                       timeout=300, log=folder / 'bringup.log')
    assert proc.returncode == 0, (folder / 'bringup.log').read_text()[-5000:]
    return read_bag(bag, require=TOPICS), (folder / 'bringup.log').read_text()


@pytest.fixture(scope='module')
def runs(tmp_path_factory):
    return [run_bringup(tmp_path_factory, f'run{i}') for i in (1, 2)]


@pytest.fixture(scope='module')
def bag(runs):
    return runs[0][0]


def test_one_state_and_one_command_pair_per_step(bag):
    expected = np.arange(STEPS + 1) * 1e-3
    for stream in (bag.joint_states, bag.motor_states, bag.motor_commands,
                   bag.controller_state):
        assert stream.stamp.shape == (STEPS + 1,)
        assert np.allclose(stream.stamp, expected, rtol=0, atol=1e-12)
    assert np.array_equal(bag.motor_commands.stamp, bag.joint_states.stamp)
    assert np.array_equal(bag.motor_states.stamp, bag.joint_states.stamp)
    assert bag.counts['/clock'] == STEPS + 1
    assert bag.motor_commands.u_m1.shape == bag.motor_commands.u_m2.shape == (STEPS + 1, 1)


def test_fault_event_at_three_seconds(bag):
    assert [(f.stamp_s, f.joint, f.actuator, f.kind, f.source) for f in bag.fault_events] == \
        [(3.0, 'joint1', 2, FAILED, 'service')]
    assert [(f.stamp_s, f.joint, f.actuator, f.kind) for f in bag.fault_requests] == \
        [(3.0, 'joint1', 2, FAILED)]


def test_actuator_2_torque_is_zero_after_the_fault_and_not_before(bag):
    ms = bag.motor_states
    tau2 = ms.effort[:, ms.names.index('joint1_motor2')]
    tau1 = ms.effort[:, ms.names.index('joint1_motor1')]
    after = ms.stamp > 3.0
    assert np.all(tau2[after] == 0.0)
    # The first command is exactly zero (the paper's zero initial errors and windup).
    before = (ms.stamp > 0.01) & (ms.stamp <= 3.0)
    assert np.count_nonzero(tau2[before]) == np.count_nonzero(before)
    assert np.count_nonzero(tau1[after]) > 0.9 * np.count_nonzero(after)
    assert np.all(np.isfinite(ms.position)) and np.max(np.abs(ms.effort)) <= 50.0


def test_bag_opens_with_the_independent_mcap_reader(bag):
    counts = read_mcap_independent(bag.path)
    assert counts == {t: c for t, c in bag.counts.items() if c}
    assert bag.counts['/diagnostics'] > 0           # the nodes' /diagnostics are recorded too


def test_two_lockstep_runs_give_identical_state_traces(runs):
    (a, _), (b, _) = runs
    for field in ('position', 'velocity', 'effort'):
        assert np.array_equal(getattr(a.joint_states, field), getattr(b.joint_states, field))
        assert np.array_equal(getattr(a.motor_states, field), getattr(b.motor_states, field))
    assert np.array_equal(a.motor_commands.u_m1, b.motor_commands.u_m1)


def test_ros_run_matches_the_offline_run(bag):
    pp = dict(node_params(CONFIG / 'paper.yaml', 'plant'), duration_s=RUN_S)
    cp = node_params(CONFIG / 'paper.yaml', 'controller')
    trace = simulate(pp, cp, [parse_fault('joint1:2@3.0', pp['joints'])])
    q_offline = trace.q()
    q_ros = bag.joint_states.position
    assert q_ros.shape == q_offline.shape
    assert np.max(np.abs(q_ros - q_offline)) <= 1e-9
    ms = bag.motor_states
    qm2 = ms.position[:, ms.names.index('joint1_motor2')]
    assert np.max(np.abs(qm2 - trace.x[:, 4])) <= 1e-9
    assert np.max(np.abs(bag.motor_commands.u_m1[:, 0] - trace.command[:, 0, 0])) <= 1e-9


def test_bringup_prints_bag_and_summary(runs):
    _, log = runs[0]
    assert 'bag: ' in log
    for key in ('max_abs_e_L_before_fault_rad', 'max_abs_e_L_after_fault_rad', 'rms_u_m1_Nm',
                'rms_u_m2_Nm'):
        assert key in log


def test_tuned_config_tracks_over_ros_as_offline(tmp_path_factory):
    """config/tuned.yaml (the main command's): the ROS lockstep run equals the offline run and
    tracks: max |e_L| over [1, 3] s <= 1e-3 rad, over [4, 10] s <= 5e-3 rad after the failure."""
    folder = tmp_path_factory.mktemp('tuned')
    proc = run_command([executable('bringup'), '--bag', str(folder / 'bag'), '--params-file',
                        str(CONFIG / 'tuned.yaml'), '--fail', 'joint1:2@3.0'],
                       timeout=600, log=folder / 'bringup.log')
    assert proc.returncode == 0
    bag = read_bag(folder / 'bag', require=TOPICS)
    pp = node_params(CONFIG / 'tuned.yaml', 'plant')
    cp = node_params(CONFIG / 'tuned.yaml', 'controller')
    trace = simulate(pp, cp, [parse_fault('joint1:2@3.0', pp['joints'])])
    assert np.max(np.abs(bag.joint_states.position - trace.q())) <= 1e-9
    t, e = bag.controller_state.stamp, np.abs(bag.controller_state.e_L[:, 0])
    assert np.max(e[(t >= 1) & (t < 3)]) <= 1e-3
    assert np.max(e[(t >= 4) & (t <= 10)]) <= 5e-3


def test_two_link_arm_fails_both_joints_over_ros_as_offline(tmp_path_factory):
    """config/two_link.yaml (run for 4.5 s) through bringup's default failure (*:2@3.0,
    actuator 2 of every joint): a service call per joint, each applied at 3 s, and the ROS
    lockstep run equal to the offline run of the paper's Fig. 3 scenario for two joints."""
    folder = tmp_path_factory.mktemp('two_link')
    params = shortened('two_link.yaml', 4.5, folder)
    proc = run_command([executable('bringup'), '--bag', str(folder / 'bag'), '--params-file',
                        str(params)], timeout=600, log=folder / 'bringup.log')
    assert proc.returncode == 0, (folder / 'bringup.log').read_text()[-5000:]
    bag = read_bag(folder / 'bag', require=TOPICS)
    pp = node_params(params, 'plant')
    cp = node_params(params, 'controller')
    assert sorted((f.stamp_s, f.joint, f.actuator, f.kind) for f in bag.fault_events) == \
        [(3.0, j, 2, FAILED) for j in sorted(pp['joints'])]
    trace = simulate(pp, cp, paper_failure(pp['joints']))
    assert bag.joint_states.position.shape == (4501, 2)
    assert np.max(np.abs(bag.joint_states.position - trace.q())) <= 1e-9
    assert np.max(np.abs(bag.motor_commands.u_m1 - trace.command[:, 0])) <= 1e-9


def test_robust_config_over_ros_finds_the_failed_actuator_as_offline(tmp_path_factory):
    """config/robust.yaml (its link-length measurement, anti-windup and actuator check run
    inside the controller node) on a plant with a 1.4 m link, 4 s with actuator 2 failing at
    3 s: the ROS lockstep run equals the offline run, the controller logs the length it
    measured and the springs it fitted (load_split travel), and logs, once, that actuator 2
    does not deliver, at the time the offline check finds it (within 0.1 s of the failure)."""
    folder = tmp_path_factory.mktemp('robust')
    params = shortened('robust.yaml', 4.0, folder)
    text = params.read_text()
    assert text.count('    mode: lockstep\n') == 1
    params.write_text(text.replace('    mode: lockstep\n',
                                   '    mode: lockstep\n    link_length_m: [1.4]\n'))
    proc = run_command([executable('bringup'), '--bag', str(folder / 'bag'), '--params-file',
                        str(params), '--fail', 'joint1:2@3.0'], timeout=600,
                       log=folder / 'bringup.log')
    log = (folder / 'bringup.log').read_text()
    assert proc.returncode == 0, log[-5000:]
    bag = read_bag(folder / 'bag', require=TOPICS)
    pp = node_params(params, 'plant')
    cp = node_params(params, 'controller')
    plant, law, steps = setup(pp, cp, [parse_fault('joint1:2@3.0', pp['joints'])])
    lockstep(plant, law, steps, lambda *_: None)
    (found,) = law.actuator_check.found()
    assert found[:2] == (2, 0) and 3.0 < found[2] <= 3.1
    assert pp['link_length_m'] == [1.4] and law.identified_length_m == pytest.approx(1.4, 1e-4)
    assert log.count(law.length_note) == 1, log[-5000:]
    assert law.split_note is not None and log.count(law.split_note) == 1, log[-5000:]
    diagnostics = last_diagnostics(folder / 'bag', 'controller')
    assert float(diagnostics['measured_link_length_m']) == pytest.approx(
        law.measured_length_m, 1e-4)
    trace = simulate(pp, cp, [parse_fault('joint1:2@3.0', pp['joints'])])
    assert np.max(np.abs(bag.joint_states.position - trace.q())) <= 1e-9
    assert log.count('actuator 2 of joint1 does not deliver its command') == 1, log[-5000:]
    assert f'(since t = {found[2]:.3f} s)' in log
