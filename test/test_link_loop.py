"""The linearised link loop of derivative_mode 'corrected' (rlfj_control.core.link_loop) and the
start-up check built on it (rlfj_control.core.sampled)."""
from pathlib import Path

import pytest

from rlfj_control.core import link_loop
from rlfj_control.core.config import node_params
from rlfj_control.core.sampled import corrected_link_loop, level_rates, sampled_data_warnings

CONFIG = Path(__file__).resolve().parents[1] / 'config'
# robust.yaml's link-level gains before the link-loop analysis (docs/design.md section 4), with
# the inner gain and the fixed split (3.7) it had then
EARLIER_ROBUST_GAINS = dict(k_L=5.0, alpha_per_s=25.0, k_I_L=300.0,
                            robust_slope_max=[1.0, 50.0, 50.0], k_eta=[30.0, 30.0],
                            failure_share_s=0.0, load_split='windup')


def test_without_integral_the_bound_is_the_routh_condition():
    """k_I_L = 0: the loop is s^3 + c s^2 + c (alpha + x) s + c x alpha (c = omega lambda),
    stable iff c > x alpha / (alpha + x) (Routh); the grid finds that lambda to its step."""
    omega, alpha, S_L, b_hat = 50.0, 25.0, 1.0, 20.0
    x = 0.5 * b_hat * S_L
    exact = x * alpha / (alpha + x) / omega
    found = link_loop.smallest_stable_ratio(omega, alpha, S_L, 0.0, b_hat)
    assert exact <= found <= exact * 1.025, (exact, found)
    assert link_loop.growth_rate(0.9 * exact, omega, alpha, S_L, 0.0, b_hat) > 0.0
    assert link_loop.growth_rate(1.1 * exact, omega, alpha, S_L, 0.0, b_hat) < 0.0


def test_integral_and_leak_raise_the_bound_and_the_largest_k_I_keeps_it():
    omega, alpha, S_L, b_hat = 50.0, 40.0, 0.6, 20.0
    base = link_loop.smallest_stable_ratio(omega, alpha, S_L, 0.0, b_hat)
    with_I = link_loop.smallest_stable_ratio(omega, alpha, S_L, 130.0, b_hat)
    assert base < with_I < link_loop.smallest_stable_ratio(omega, alpha, S_L, 300.0, b_hat)
    k_max = link_loop.largest_stable_k_I(0.148, omega, alpha, S_L, b_hat)
    assert link_loop.smallest_stable_ratio(omega, alpha, S_L, k_max, b_hat) <= 0.148 / 1.25
    assert link_loop.smallest_stable_ratio(omega, alpha, S_L, 1.1 * k_max, b_hat) > 0.148 / 1.25


@pytest.mark.parametrize('gains, warns', [({}, False), (EARLIER_ROBUST_GAINS, True),
                                          (dict(k_I_L=500.0), True)])
def test_start_up_check_warns_where_the_box_leaves_the_stable_range(gains, warns):
    """robust.yaml's gains keep lambda = 0.148 (m, L x1.5, K x0.5) 1.25 x above the bound; its
    earlier gains and k_I_L = 500 alone do not. The suggestion names the rule's numbers."""
    p = dict(node_params(CONFIG / 'robust.yaml', 'controller'), **gains)
    found = [w for w in sampled_data_warnings(p) if w.startswith('link loop')]
    assert bool(found) == warns, found
    if warns:
        assert 'box reaches lambda = 0.148' in found[0] and 'S_L' in found[0], found
    if gains == dict(k_I_L=500.0):
        assert 'suggest k_I_L <= 456 (from 500)' in found[0], found   # the shipped slope, k_eta 45


def test_bounds_bracket_the_corners_the_simulator_lost():
    """test_issue3_core's unlimited runs: with the earlier gains the corners at lambda = 0.148
    diverge with both actuators and those at 0.296 do not; with robust.yaml's gains none does.
    The model's bound lies between for the earlier gains and below 0.148 for the shipped ones."""
    for gains, lo, hi in ((EARLIER_ROBUST_GAINS, 0.148, 0.296), ({}, 0.0, 0.148)):
        p = dict(node_params(CONFIG / 'robust.yaml', 'controller'), **gains)
        rates = level_rates(p)
        loop = corrected_link_loop(p, rates, rates['_'])
        assert lo < loop['stable_from'] < hi, (gains, loop)
        assert loop['lambda_min'] == pytest.approx(0.5 / 3.375)
        assert loop['lambda_max'] == pytest.approx(1.5 / 0.125)


def test_a_moved_model_mass_moves_the_ratio_range_by_its_scale():
    """model_mass_position p: M_hat is (1 + p u) times the centre's, so every plant's lambda is
    that much larger; the range of the box's corners, computed directly from the moved model."""
    p = dict(node_params(CONFIG / 'robust.yaml', 'controller'), model_mass_position=1.5)
    rates = level_rates(p)
    loop = corrected_link_loop(p, rates, rates['_'])
    b_hat = 20.0 / 1.75                                   # K_bar_T_hat / (m_hat L^2), L = 1 m
    corners = [(kt / (m * L * L)) / b_hat for kt in (10.0, 30.0) for m in (0.5, 1.5)
               for L in (0.5, 1.5)]
    assert loop['lambda_min'] == pytest.approx(min(corners))
    assert loop['lambda_max'] == pytest.approx(max(corners))
