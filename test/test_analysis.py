"""analyze / compare / the guarantee check: metrics, figures, bad input (issue 4, items 1-3, 6).

Synthetic bags are real rclpy messages written by the real BagWriter; one short lockstep run
of config/tuned.yaml (2.5 s, actuator 2 failing at 1.8 s) gives a bag of the real system.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
import yaml
from rclpy.serialization import serialize_message

from rlfj_control.analysis import cli
from rlfj_control.analysis.figures import Run, write_fig23
from rlfj_control.analysis.recording import load_params
from rlfj_control.bag.writer import BagWriter
from rlfj_control.core import guarantee as g
from rlfj_control.core.law import make_law
from rlfj_control.core.config import node_params
from rlfj_control.core.metrics import recovery_time, run_metrics, total_variation
from rlfj_control.nodes.common import EVENT_QOS, STREAM_QOS
from rlfj_control.nodes.wire import motor_names

from conftest import CONFIG, ROOT, executable, run_command

TYPES = {'/joint_states': 'sensor_msgs/msg/JointState',
         '/motor_states': 'sensor_msgs/msg/JointState',
         '/motor_commands': 'rlfj_msgs/msg/MotorCommand',
         '/controller_state': 'rlfj_msgs/msg/ControllerState',
         '/fault_events': 'rlfj_msgs/msg/FaultEvent'}
DT = 1e-3


# --- synthetic bags -------------------------------------------------------------------------

def known_run(n_samples: int = 4001, fault: float = 2.0):
    """A 1-joint run with known signals: e_L = 1e-3 sin(2 pi t) before the fault, then a
    0.01 rad step decaying at 5 /s; torques 2 / 1 N m before, 3 / 0 after; u_m2 at 50 N m
    (the limit) for 10 samples."""
    t = np.arange(n_samples) * DT
    e = np.where(t < fault, 1e-3 * np.sin(2 * np.pi * t), 0.01 * np.exp(-5 * (t - fault)))
    tau = np.where(t[:, None] < fault, [2.0, 1.0], [3.0, 0.0])
    u = tau.copy()
    u[100:110, 1] = 50.0
    return t, e, tau, u


def write_bag(path, t, e_L, tau, u, joints=('joint1',), fault=2.0, topics=tuple(TYPES)):
    """A bag of the signals (e_L and torques per joint), written through BagWriter."""
    from rlfj_msgs.msg import ControllerState, FaultEvent, MotorCommand
    from sensor_msgs.msg import JointState

    n = len(joints)
    with BagWriter(path) as bag:
        for topic in topics:
            bag.add_topic(topic, TYPES[topic],
                          [EVENT_QOS if topic == '/fault_events' else STREAM_QOS])

        def put(topic, msg, k):
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k * 1_000_000,
                                                                    1_000_000_000)
            if topic in topics:
                bag.write(topic, serialize_message(msg), 1_700_000_000_000_000_000 + k * 10**6)

        if fault is not None:
            put('/fault_events', FaultEvent(joint=joints[0], actuator=2,
                                            kind=FaultEvent.FAILED, source='test'),
                int(round(fault / DT)))
        for k in range(len(t)):
            e = np.full(n, e_L[k])
            q = np.pi / 2 + np.sin(t[k]) - e          # q_d of (5.2) minus e_L
            put('/joint_states', JointState(name=list(joints), position=q.tolist(),
                                            velocity=[0.0] * n, effort=[0.0] * n), k)
            put('/motor_states', JointState(name=motor_names(joints), position=[0.0] * 2 * n,
                                            velocity=[0.0] * 2 * n,
                                            effort=[tau[k, 0]] * n + [tau[k, 1]] * n), k)
            put('/motor_commands', MotorCommand(joint_names=list(joints), u_m1=[u[k, 0]] * n,
                                                u_m2=[u[k, 1]] * n), k)
            put('/controller_state', ControllerState(
                law='robust', joint_names=list(joints), e_l=e.tolist(), de_l=[0.0] * n,
                r_l=[0.0] * n, u_m1=[u[k, 0]] * n, u_m2=[u[k, 1]] * n, x_norm=abs(e_L[k]),
                gamma_2=1.6875), k)
    return path


@pytest.fixture(scope='module')
def known_bag(tmp_path_factory):
    t, e, tau, u = known_run()
    return write_bag(tmp_path_factory.mktemp('known') / 'bag', t, e, tau, u)


# --- metrics ----------------------------------------------------------------------------------

def test_metrics_of_a_known_signal():
    t, e, tau, u = known_run()
    m = run_metrics(t, e[:, None], t, tau, u, ['j_motor1', 'j_motor2'], 2.0, [50.0, 50.0])
    assert m['fault_time_s'] == 2.0
    assert m['max_abs_e_L_before_fault_rad'] == pytest.approx(1e-3, rel=1e-5)
    assert m['rms_e_L_before_fault_rad'] == pytest.approx(1e-3 / math.sqrt(2), rel=1e-3)
    assert m['max_abs_e_L_after_fault_rad'] == pytest.approx(0.01)
    after = t >= 2.0
    assert m['rms_e_L_after_fault_rad'] == pytest.approx(
        math.sqrt(np.mean(e[after] ** 2)), rel=1e-12)
    # back under 2e-3 rad when 0.01 exp(-5 s) < 2e-3: s = ln(5) / 5 (to one sample)
    assert m['recovery_threshold_rad'] == pytest.approx(2e-3, rel=1e-5)
    assert m['recovery_time_s'] == pytest.approx(math.log(5) / 5, abs=DT)
    assert m['rms_tau_j_motor1_before_fault_Nm'] == pytest.approx(2.0)
    assert m['rms_tau_j_motor2_after_fault_Nm'] == 0.0
    assert m['torque_ratio_j_motor1_to_j_motor2_before_fault'] == pytest.approx(2.0)
    assert m['total_variation_u_j_motor2_Nm'] == pytest.approx(2 * 49.0 + 1.0)
    assert m['samples_at_limit_u_j_motor2'] == 10 and m['samples_at_limit_u_j_motor1'] == 0


def test_recovery_time_cases():
    t = np.arange(10.0)
    e = np.array([0, 0, 0, 5, 5, 1, 5, 1, 1, 1.0])
    assert recovery_time(t, e, 3.0, 2.0) == 4.0        # last violation at 6: back at 7
    assert recovery_time(t, e, 7.0, 2.0) == 0.0        # never above after the fault
    assert recovery_time(t, np.r_[e[:-1], 9.0], 3.0, 2.0) == math.inf   # still above at the end
    assert math.isnan(recovery_time(t, e, 20.0, 2.0))
    assert total_variation(np.array([[0.0], [2.0], [1.0]]))[0] == 3.0


def test_analyze_a_known_bag_writes_figures_and_json(known_bag, tmp_path, capsys):
    assert cli.analyze_main([str(known_bag), '--out', str(tmp_path / 'out'),
                             '--torque-limit', '50', '50']) == 0
    text = capsys.readouterr().out
    assert 'recovery_time_s' in text and 'guarantee: not checked' in text
    m = json.loads((tmp_path / 'out' / 'metrics.json').read_text())
    assert m['recovery_time_s'] == pytest.approx(math.log(5) / 5, abs=DT)
    assert m['samples_at_limit_u_joint1_motor2'] == 10
    fig = json.loads((tmp_path / 'out' / 'fig23.json').read_text())
    run = fig['runs'][0]
    assert run['fault_time_s'] == 2.0
    t, e, tau, _ = known_run()
    np.testing.assert_allclose(run['series']['e_L']['joints']['joint1'], e, atol=1e-15)
    np.testing.assert_allclose(run['series']['tau_1']['joints']['joint1'], tau[:, 0])
    assert (tmp_path / 'out' / 'fig23.png').read_bytes()[:4] == b'\x89PNG'


def test_robot_bag_without_controller_state_uses_the_params_trajectory(tmp_path, capsys):
    t, e, tau, u = known_run()
    bag = write_bag(tmp_path / 'bag', t, e, tau, u, fault=None,
                    topics=('/joint_states', '/motor_states', '/motor_commands'))
    assert cli.analyze_main([str(bag), '--out', str(tmp_path / 'out'), '--fault-time', '2',
                             '--params-file', str(CONFIG / 'paper.yaml'),
                             '--no-guarantee']) == 0
    assert 'params file' in capsys.readouterr().out
    m = json.loads((tmp_path / 'out' / 'metrics.json').read_text())
    assert m['max_abs_e_L_after_fault_rad'] == pytest.approx(0.01, rel=1e-9)
    assert m['recovery_time_s'] == pytest.approx(math.log(5) / 5, abs=DT)


def test_compare_puts_bags_side_by_side(known_bag, tmp_path, capsys):
    t, e, tau, u = known_run()
    other = write_bag(tmp_path / 'other', t, 2 * e, tau, u)
    assert cli.compare_main([str(known_bag), str(other), '--out', str(tmp_path / 'cmp')]) == 0
    header, *rows = capsys.readouterr().out.splitlines()
    assert 'bag' in header and 'other' in header
    row = next(r for r in rows if r.startswith('max_abs_e_L_after_fault_rad'))
    assert row.split()[1:3] == ['0.01', '0.02']
    fig = json.loads((tmp_path / 'cmp' / 'fig23.json').read_text())
    assert [r['label'] for r in fig['runs']] == ['bag', 'other']
    assert (tmp_path / 'cmp' / 'fig23.png').is_file()


def test_fig23_png_and_json_hold_the_series(tmp_path):
    t = np.linspace(0.0, 4.0, 401)
    e = 1e-3 * np.sin(t)
    runs = [Run('a', t, e, np.cos(t), 2.0 * t, -t, fault_time=3.0),
            Run('b', t, np.stack((e, 2 * e), axis=1), np.zeros((401, 2)), t[:, None] * [1, 2],
                t[:, None] * [3, 4], joints=['j1', 'j2'])]
    png, js = write_fig23(runs, tmp_path / 'sub' / 'fig.png', title='test')
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    data = json.loads(js.read_text())
    assert [p[0] for p in data['panels']] == ['e_L', 'de_L', 'tau_1', 'tau_2']
    assert data['runs'][0]['fault_time_s'] == 3.0 and data['runs'][1]['fault_time_s'] is None
    assert np.allclose(data['runs'][0]['series']['tau_1']['joints']['joint1'], 2.0 * t)
    assert np.allclose(data['runs'][1]['series']['e_L']['joints']['j2'], 2 * e)


# --- the guarantee math ----------------------------------------------------------------------

def test_constants_of_the_paper_config_by_hand():
    law = make_law(node_params(CONFIG / 'paper.yaml', 'controller'))
    c = g.constants(law.bounds, law.gains, 1)
    # m_L = 0.5^3 (m L^2 at -50 %), j_L = 0.5: lambda_1 = 1/2 min{0.125, 1, 0.5} (3.19)
    assert c.lambda_1 == pytest.approx(0.0625)
    assert c.gamma_2 == pytest.approx(0.5 * 3.375)               # 1/2 m_U, m_U = 1.5^3
    assert c.lambda_3 == 5.0                                     # min{110/2, 5, 5, 5, 5}
    assert c.eps == pytest.approx(0.01 + 2 * 0.1 + 2 * 0.1)      # (3.22)
    assert g.ultimate_ball(c, c.eps) == pytest.approx(math.sqrt(0.41 / (0.0625 * 5)))


def test_envelopes_by_hand():
    c = g.Constants(lambda_1=0.5, gamma_2=1.0, lambda_3=2.0, eps=1.0, alpha=3.0, n=2,
                    slope_max=(2.0, 0.0, 4.0))
    t = np.array([0.0, 0.5, 50.0])
    x0 = 3.0
    env = g.envelope_x(c, t, x0, c.eps)
    # (A.4): sqrt(gamma_2/lambda_1 x0^2 e^-2t + eps/(lambda_1 lambda_3) (1 - e^-2t))
    assert env[0] == pytest.approx(math.sqrt(18.0))
    assert env[1] == pytest.approx(math.sqrt(18.0 * math.exp(-1) + 1.0 * (1 - math.exp(-1))))
    assert env[2] == pytest.approx(g.ultimate_ball(c, c.eps)) and env[2] == pytest.approx(1.0)
    a, b = g.ab(c, x0, c.eps)
    assert (a, b) == (1.0, 17.0)                                 # (3.37)
    env336 = g.envelope_x_336(c, t, x0, c.eps)
    assert env336[1] == pytest.approx(1.0 + math.sqrt(17.0) * math.exp(-0.5))   # (3.36)
    assert np.all(env336 >= env - 1e-12)                         # (3.36) is the looser one
    e = g.envelope_e(c, t, 0.2, x0, c.eps)                       # (3.39)
    s = 0.5
    assert e[1] == pytest.approx(2 * math.exp(-3 * s) * 0.2 + 2 / 3 * (1 - math.exp(-3 * s))
                                 + 4 * math.sqrt(17) / 4 * (math.exp(-s) - math.exp(-3 * s)))
    assert e[2] == pytest.approx(g.e_L_ultimate(c, c.eps)) and e[2] == pytest.approx(2 / 3)
    # 2 alpha = lambda_3: the limit n sqrt(b) t e^-alpha t
    c2 = g.Constants(0.5, 1.0, 6.0, 1.0, 3.0, 2, (0.0, 0.0, 0.0))
    near = g.Constants(0.5, 1.0, 6.0 * (1 + 1e-7), 1.0, 3.0, 2, (0.0, 0.0, 0.0))
    assert g.envelope_e(c2, t, 0.2, x0, 1.0)[1] == pytest.approx(
        g.envelope_e(near, t, 0.2, x0, 1.0)[1], rel=1e-6)
    # slope caps: eps + rho_L^2/2 + (rho_pi1^2 + rho_pi2^2)/4, rho_eta not capped
    eps = g.eps_effective(c, np.array([2.0]), np.array([[5.0], [5.0]]), np.array([[2.0], [4.0]]))
    assert eps[0] == pytest.approx(1.0 + 2.0 + 5.0)


# --- the real system: a short lockstep run of config/tuned.yaml ------------------------------

@pytest.fixture(scope='module')
def scenario(tmp_path_factory):
    folder = tmp_path_factory.mktemp('scenario')
    cfg = yaml.safe_load((CONFIG / 'tuned.yaml').read_text())
    cfg['plant']['ros__parameters']['duration_s'] = 2.5
    params = folder / 'short.yaml'
    params.write_text(yaml.safe_dump(cfg))
    bag = folder / 'bag'
    proc = run_command([executable('bringup'), '--bag', str(bag), '--params-file', str(params),
                        '--fail', 'joint1:2@1.8'], timeout=300, log=folder / 'bringup.log')
    assert proc.returncode == 0, (folder / 'bringup.log').read_text()[-5000:]
    return bag, params


def test_guarantee_on_a_recorded_run(scenario, tmp_path):
    bag, params = scenario
    res = cli.analyze(bag, params, tmp_path / 'out')
    rep = res.guarantee
    assert 'ModelDerivativeLaw' in rep.law and "'model'" in rep.law
    assert res.metrics['fault_time_s'] == pytest.approx(1.8)
    assert rep.lambda_3 == 40.0 and rep.eps == pytest.approx(12 + 0.2 + 8)
    assert rep.eps_bar > rep.eps                      # the slope caps enlarge epsilon
    assert rep.B_0 == pytest.approx(math.sqrt(rep.eps_bar / (rep.lambda_1 * rep.lambda_3)))
    t = rep.series['t_s']
    # before the fault, on the nominal plant, ||x|| stays inside (A.4) and e_L inside (3.39)
    before = t < 1.8
    assert np.all(rep.series['x_norm'][before] <= rep.series['envelope_A4'][before])
    assert math.isnan(rep.e_L_first_exit_s) or rep.e_L_first_exit_s >= 1.8
    assert rep.plant_in_box == 'yes'
    held = rep.assumption['rho_L >= ||w_L||']
    assert held['before_fault'] == 1.0
    for f in ('guarantee.png', 'guarantee.json', 'fig23.png', 'fig23.json', 'metrics.json'):
        assert (tmp_path / 'out' / f).is_file()


def test_link_residual_is_the_disturbance_on_the_nominal_plant(scenario):
    """'model' mode on the true = nominal plant: what rho_L must dominate, w_L - w_hat_L, is
    T_L = 0.1 sin(10 t) alone; this checks the residual's reconstruction end to end."""
    from rlfj_control.analysis import guarantee_check as gc
    from rlfj_control.analysis.recording import load_recording
    from rlfj_control.core.model import model_from_params

    bag, params = scenario
    p = load_params(params)
    rec = load_recording(bag, p)
    r = gc._recorded(rec)
    law = make_law(p.controller)
    T_L = 0.1 * np.sin(10 * r.t)[:, None]
    T_m = np.stack((T_L, T_L))
    w_L, _, _ = g.residuals(model_from_params(p.plant), r, T_L, T_m, law)
    sel = (r.t > 0.01) & (r.t < 1.79)
    np.testing.assert_allclose(w_L[sel, 0], T_L[sel, 0], atol=1e-3)


# --- bad input: one line naming the problem, exit code 2 -------------------------------------

def _bad(argv, capsys, *words, main=cli.analyze_main):
    assert main([str(a) for a in argv]) == 2
    err = capsys.readouterr().err.strip()
    assert '\n' not in err and 'Traceback' not in err, err
    for w in words:
        assert w in err, err
    return err


def test_bad_input(known_bag, tmp_path, capsys):
    _bad([tmp_path / 'nowhere'], capsys, 'does not exist')
    (tmp_path / 'file.txt').write_text('x')
    _bad([tmp_path / 'file.txt'], capsys, 'not a bag folder')
    (tmp_path / 'folder').mkdir()
    _bad([tmp_path / 'folder'], capsys, 'no metadata.yaml')
    with BagWriter(tmp_path / 'empty') as bag:
        bag.add_topic('/joint_states', TYPES['/joint_states'], [STREAM_QOS])
    _bad([tmp_path / 'empty'], capsys, 'empty')
    corrupt = tmp_path / 'corrupt'
    corrupt.mkdir()
    for f in known_bag.iterdir():
        data = f.read_bytes()
        (corrupt / f.name).write_bytes(data if f.suffix != '.mcap' else
                                       data[:len(data) // 3] + b'\xff' * 2000
                                       + data[len(data) // 3 + 2000:])
    _bad([corrupt], capsys, 'cannot read bag')
    t, e, tau, u = known_run(50)
    missing = write_bag(tmp_path / 'missing', t, e, tau, u,
                        topics=('/joint_states', '/motor_states', '/controller_state'))
    _bad([missing], capsys, '/motor_commands')
    other = write_bag(tmp_path / 'other', t, e, tau, u, joints=('shoulder', 'elbow'))
    _bad([other, '--params-file', CONFIG / 'tuned.yaml'], capsys, 'another robot',
         "['shoulder', 'elbow']", "['joint1']")
    no_cs = write_bag(tmp_path / 'no_cs', t, e, tau, u,
                      topics=('/joint_states', '/motor_states', '/motor_commands'))
    _bad([no_cs], capsys, '/controller_state', '--params-file')
    _bad([known_bag, '--params-file', tmp_path / 'file.txt'], capsys, 'file.txt')
    # the synthetic bag's gamma_2 is the paper's; a params file with other bounds is refused
    cfg = yaml.safe_load((CONFIG / 'paper.yaml').read_text())
    cfg['controller']['ros__parameters']['uncertainty'] = 0.2
    (tmp_path / 'u02.yaml').write_text(yaml.safe_dump(cfg))
    _bad([known_bag, '--params-file', tmp_path / 'u02.yaml'], capsys, 'does not match',
         'gamma_2')
    _bad([known_bag, corrupt], capsys, 'cannot read bag', main=cli.compare_main)


def test_bad_input_from_the_command_line_has_no_traceback(tmp_path):
    proc = subprocess.run([sys.executable, '-m', 'rlfj_control.analysis.cli', 'analyze',
                           str(tmp_path)], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2
    assert proc.stderr.strip() == f'analyze: {tmp_path} is not a rosbag2 bag: it has no ' \
                                  'metadata.yaml'
