"""The offline closed loop: the paper's scenario, deterministic and finite (no ROS)."""
import numpy as np
import pytest

from rlfj_control.core.config import node_params
from rlfj_sim.offline import main, paper_failure, parse_fault, parse_faults, simulate

from conftest import CONFIG


@pytest.fixture(scope='module')
def paper_run():
    pp = node_params(CONFIG / 'paper.yaml', 'plant')
    cp = node_params(CONFIG / 'paper.yaml', 'controller')
    pp['duration_s'] = 5.0
    fault = parse_fault('joint1:2@3.0', pp['joints'])
    return pp, cp, fault, simulate(pp, cp, [fault])


def test_run_is_finite_and_within_torque_limits(paper_run):
    pp, _, _, trace = paper_run
    assert len(trace.t) == 5001 and trace.t[-1] == 5.0
    assert np.all(np.isfinite(trace.x)) and np.all(np.isfinite(trace.command))
    assert np.max(np.abs(trace.applied)) <= 50.0


def test_fault_takes_effect_at_three_seconds(paper_run):
    _, _, _, trace = paper_run
    assert [(f.at_time, f.joint, f.actuator, f.failed) for f in trace.faults] == \
        [(3.0, 0, 2, True)]
    after = trace.t > 3.0
    assert np.all(trace.applied[after, 1] == 0.0)
    assert np.any(trace.applied[~after, 1] != 0.0)
    assert np.any(trace.applied[after, 0] != 0.0)


def test_same_run_twice_is_identical(paper_run):
    pp, cp, fault, trace = paper_run
    again = simulate(pp, cp, [fault])
    assert np.array_equal(again.x, trace.x) and np.array_equal(again.command, trace.command)


def test_command_line_prints_the_summary(capsys):
    assert main(['--params-file', str(CONFIG / 'paper.yaml'), '--fail', 'joint1:2@3.0']) == 0
    out = capsys.readouterr().out
    assert 'max_abs_e_L_after_fault_rad' in out and 'rms_u_m2_Nm' in out


@pytest.mark.parametrize('text, words', [
    ('joint9:2@3', 'unknown joint'), ('joint1:3@3', 'actuator must be 1 or 2'),
    ('joint1-2', 'expected JOINT:ACTUATOR@TIME')])
def test_bad_fault_text_is_refused(text, words):
    with pytest.raises(ValueError, match=words):
        parse_fault(text, ['joint1'])


def test_star_fails_the_actuator_of_every_joint():
    joints = ['shoulder', 'elbow']
    assert parse_faults('*:2@3.0', joints) == paper_failure(joints)
    assert [(f.joint, f.actuator, f.at_time) for f in parse_faults('*:1@0.5', joints)] == \
        [(0, 1, 0.5), (1, 1, 0.5)]
    assert parse_faults('elbow:2@1', joints) == [parse_fault('elbow:2@1', joints)]
    with pytest.raises(ValueError, match='actuator must be 1 or 2'):
        parse_faults('*:0@1', joints)
