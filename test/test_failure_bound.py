"""The failure-recovery bound (rlfj_sim.failure_bound): from exact tracking with equal windups
(or equal torques, load_split 'torque', or equal travel, 'travel'), actuator 2 failing at 3 s,
what actuator 1 alone needs
to keep |e_L| <= 5e-2 rad from 4 s."""
from __future__ import annotations

import math

import numpy as np
import pytest

from rlfj_control.core.bounds import Box
from rlfj_control.core.config import node_params
from rlfj_control.core.model import model_from_params
from rlfj_sim.check_issue3 import corner_plants
from rlfj_sim.failure_bound import failure_verdict, main, tracking_state

from conftest import CONFIG


@pytest.fixture(scope='module')
def robust():
    """robust.yaml with the paper's split (3.7): the other load_split in the last tests."""
    return node_params(CONFIG / 'robust.yaml', 'plant'), dict(
        node_params(CONFIG / 'robust.yaml', 'controller'), load_split='windup')


def _q_d(t, derivative=0):
    return [math.pi / 2 + math.sin(t), math.cos(t), -math.sin(t), -math.cos(t)][derivative]


@pytest.mark.parametrize('t', [0.4, 3.0])
def test_tracking_state_has_equal_windups_and_the_link_on_q_d(robust, t):
    """On a corner with unequal actuators and a gear ratio: the model (2.1)-(2.3) at the state
    gives ddq = ddq_d(t) (with the plant's T_L(t)), z_1 = z_2 and dz_1 = dz_2, and the windup
    rate is the time derivative of the windup along exact tracking."""
    pp, cp = robust
    corner = dict((n, p) for n, p, _ in corner_plants(pp, Box.from_params(cp)))['corner+++-+--+']
    corner = dict(corner, gear_ratio_1=[2.0], gear_ratio_2=[2.0])
    model = model_from_params(corner)
    x = np.array(tracking_state(corner, cp, t))
    T_L = corner['T_L_amplitude_Nm'] * math.sin(corner['T_L_frequency_rad_s'] * t)
    dx = model.derivative(x, np.zeros(1), np.zeros(1), np.array([T_L]), np.zeros(1),
                          np.zeros(1))
    assert x[0] == pytest.approx(_q_d(t)) and x[1] == pytest.approx(_q_d(t, 1))
    assert dx[1] == pytest.approx(_q_d(t, 2), abs=1e-12)
    z1, z2 = model.windup(x[0], x[2], x[4])
    assert z1 == pytest.approx(z2, abs=1e-15) and z1 > 0.3
    h = 1e-5
    zs = [model.windup(*np.array(tracking_state(corner, cp, s))[[0, 2, 4]])[0]
          for s in (t - h, t + h)]
    dz1 = x[3] - x[1] / 2.0
    assert dz1 == pytest.approx((zs[1] - zs[0]) / (2 * h), rel=1e-6)
    assert x[5] - x[1] / 2.0 == pytest.approx(dz1, abs=1e-15)


def test_nominal_plant_recovers_within_the_limit(robust):
    """The nominal plant: an input on actuator 1 alone keeps |e_L| <= 5e-2 rad from 4 s
    (checked open loop on the plant, actuator 2 failed) within +/-50 N m, and it needs at
    least the lower bound."""
    pp, cp = robust
    v = failure_verdict(pp, cp)
    assert v.feasible and not v.impossible, v
    assert v.err <= 5e-2 and v.low <= v.peak < 20.0, v


def test_heavy_corner_with_a_soft_remaining_spring_cannot_recover(robust):
    """corner+++-+--+ (m, L, J_1, B_1 x1.5, K_1 x0.5; actuator 2 light and stiff), the worst
    plant of check_issue3's failure figure: from exact tracking with equal windups, no input
    within +/-50 N m on actuator 1 keeps |e_L| <= 5e-2 rad over [4, 4.2] s (a shorter window
    than the figure's, so fewer constraints: the bound holds for [4, 10] s too), while with more
    torque an input found does it (checked on the plant): the bracket."""
    pp, cp = robust
    corner = dict((n, p) for n, p, _ in corner_plants(pp, Box.from_params(cp)))['corner+++-+--+']
    v = failure_verdict(corner, cp, t_end=4.2)
    assert v.impossible and not v.feasible, v
    assert v.range_free_tried and v.low > 60.0, v
    assert v.err <= 5e-2 and v.low <= v.peak < 100.0, v


def test_unknown_plant_name_is_refused(capsys):
    assert main(['--only', 'corner+', '--no-corners', '--plants', '0']) == 2
    assert 'no plant named corner+' in capsys.readouterr().err


def test_a_plant_where_the_simplex_reports_numerical_trouble_gets_its_verdict(robust):
    """corner++-++---: HiGHS' dual simplex returned status 4 (numerical difficulties) on the
    first SLP step, which ended the whole failure_bound run; the interior-point retry solves it
    and the plant gets a verdict (an input within the limit, checked on the plant)."""
    pp, cp = robust
    corner = dict((n, p) for n, p, _ in corner_plants(pp, Box.from_params(cp)))['corner++-++---']
    v = failure_verdict(corner, cp)
    assert v.feasible and v.err <= 5e-2 and v.low <= v.peak, v


@pytest.mark.parametrize('t', [0.4, 3.0])
@pytest.mark.parametrize('split, power', [('torque', 1), ('travel', 2)])
def test_a_split_of_the_load_shares_the_same_torque_as_equal_windups(robust, split, power, t):
    """load_split 'torque': equal torques, K_bar_1 z_1 = K_bar_2 z_2; 'travel': torques in
    inverse proportion to the springs, K_bar_1^2 z_1 = K_bar_2^2 z_2 (and so their rates); the
    sum of the torques and its rate the equal-windup state's, the link state the same."""
    pp, cp = robust
    corner = dict((n, p) for n, p, _ in corner_plants(pp, Box.from_params(cp)))['corner+++-+--+']
    model = model_from_params(corner)
    K1, K2 = float(model.act1.K_bar[0]), float(model.act2.K_bar[0])
    x = np.array(tracking_state(corner, dict(cp, load_split=split), t))
    w = np.array(tracking_state(corner, cp, t))
    z1, z2 = model.windup(x[0], x[2], x[4])
    dz1, dz2 = model.windup(x[1], x[3], x[5])
    zw, dzw = model.windup(w[0], w[2], w[4])[0], model.windup(w[1], w[3], w[5])[0]
    assert K1 != K2 and K1 ** power * z1 == pytest.approx(K2 ** power * z2, rel=1e-14)
    assert K1 ** power * dz1 == pytest.approx(K2 ** power * dz2, rel=1e-12)
    assert K1 * z1 + K2 * z2 == pytest.approx((K1 + K2) * zw, rel=1e-14)
    assert K1 * dz1 + K2 * dz2 == pytest.approx((K1 + K2) * dzw, rel=1e-12)
    assert x[:2].tolist() == w[:2].tolist()
