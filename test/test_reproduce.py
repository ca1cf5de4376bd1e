"""Reduced runs of each case of docs/reproduction.md (rlfj_sim.reproduce): continuous time
against 1 kHz, divergence without the torque limit, load sharing with unequal actuators."""
import numpy as np

from rlfj_sim.reproduce import (STOP_RAD, continuous_run, first_sample_bound, load, sampled_run,
                                sharing_of, unequal)

from conftest import CONFIG


def shortened(params, seconds):
    pp, cp = params
    return {**pp, 'duration_s': seconds}, cp


def test_continuous_and_1khz_differ_only_by_the_first_held_sample():
    """paper.yaml over the first 50 ms: both loops command +50 N m (the limit) from the first
    millisecond on, so they differ only in the first sample: the 1 kHz loop holds u_m(0) = 0
    over [0, dt) where the continuous law is at the limit from t = 0+. That is a rotor
    velocity difference of u_lim dt / J_i per actuator, hence a link angle difference of at
    most sum_i K_bar_i u_lim dt t^3 / (6 J_i M) (``first_sample_bound``), 2.1e-5 rad at 50 ms;
    the integrator adds rtol |q| ~ 2e-10 rad."""
    pp, cp = shortened(load(CONFIG / 'paper.yaml'), 0.05)
    ct = continuous_run('ct', pp, cp, rtol=1e-10)
    zoh = sampled_run('zoh', pp, cp)
    lim = pp['torque_limit_Nm'][0]
    for run in (ct, zoh):
        held = run.t >= 1e-3
        assert np.all(run.u_m1[held] == lim) and np.all(run.u_m2[held] == lim)
    assert np.array_equal(ct.t[:len(zoh.t)], zoh.t)
    t = zoh.t
    bound = first_sample_bound(pp, t)
    diff = np.abs(ct.e_L[:len(t), 0] - zoh.e_L[:, 0])
    assert np.all(diff <= bound + 1e-9), float(np.max(diff - bound))   # + rtol |q|
    assert diff[-1] >= 0.5 * bound[-1]          # the first held sample is visible, not lost


def test_paper_law_diverges_in_continuous_time_without_the_torque_limit():
    """The paper's law with u_dot = 0 and no limit passes |e_L| = 10 rad within 1 s; with the
    +/-50 N m limit it stays below that bound over the same second."""
    params = shortened(load(CONFIG / 'paper.yaml'), 1.0)
    free = continuous_run('free', *params, torque_limit=False)
    assert free.stopped_at is not None and free.stopped_at < 1.0
    assert np.max(np.abs(free.e_L)) > 0.9 * STOP_RAD
    assert np.max(np.abs(free.u_m1)) > 1e4               # torques far beyond +/-50 N m
    limited = continuous_run('limited', *params)
    assert limited.stopped_at is None and limited.t[-1] == 1.0


def test_unequal_actuators_share_by_stiffness_with_the_law_not_with_the_baseline():
    """Section IV: with the law z_1 ~ z_2 (4.1), so tau_1 / tau_2 = K_bar_1 / K_bar_2 = 2;
    the baseline splits the command equally (u_m1 = u_m2), not by stiffness."""
    law = sampled_run('law', *unequal(*shortened(load(CONFIG / 'tuned.yaml'), 1.5)))
    ratio = sharing_of(law)['rms_tau1_over_rms_tau2_1_to_3s']
    assert abs(ratio - 2.0) < 0.02, ratio
    base = sampled_run('base', *unequal(*shortened(load(CONFIG / 'paper.yaml', law='pd_gravity'),
                                                   1.5)))
    share = sharing_of(base)
    assert abs(share['rms_u_m1_over_rms_u_m2_1_to_3s'] - 1.0) < 1e-9
    assert abs(share['rms_tau1_over_rms_tau2_1_to_3s'] - 2.0) > 0.3
