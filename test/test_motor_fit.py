"""Equal torques and equal travel from the springs fitted over the start-up (parameter
load_split 'torque', 'travel'; rlfj_control/core/motor_fit.py and core/shares.py's
balanced_shares), with robust.yaml (load_split 'travel')."""
import numpy as np
import pytest

from rlfj_control.core.bounds import Box
from rlfj_control.core.config import node_params
from rlfj_control.core.law import make_law
from rlfj_control.core.model import model_from_params
from rlfj_control.core.motor_fit import MAX_WINDOWS, MotorFit
from rlfj_control.core.params import CONTROLLER_PARAMS, ParameterError, validate
from rlfj_control.core.shares import ShareSchedule, balanced_shares
from rlfj_sim.check_issue3 import corner_plants, random_plants, scenario
from rlfj_sim.offline import lockstep, setup
from rlfj_sim.param_change import SwitchingLaw
from rlfj_sim.plant import FaultAction

from conftest import CONFIG

PP = node_params(CONFIG / 'robust.yaml', 'plant')
CP = node_params(CONFIG / 'robust.yaml', 'controller')
WINDUP = validate(CONTROLLER_PARAMS, dict(CP, load_split='windup'))
TORQUE = validate(CONTROLLER_PARAMS, dict(CP, load_split='torque'))


def corner(name):
    return next(p for n, p, _ in corner_plants(PP, Box.from_params(CP)) if n == name)


def kappa_true(p):
    m, nominal = model_from_params(p), model_from_params(CP)
    return np.array([m.act1.K_bar / nominal.act1.K_bar, m.act2.K_bar / nominal.act2.K_bar])


def test_balanced_shares_give_equal_plant_torques_and_keep_the_models_sum():
    """kappa_i K_bar_hat_i s_i equal for both actuators; sum s_i K_bar_hat_i = K_bar_hat_T (the
    incremental observer's loop gain 1); equal springs give the paper's split."""
    rng = np.random.default_rng(7)
    K = rng.uniform(5.0, 20.0, (2, 3))
    kappa = rng.uniform(0.5, 1.5, (2, 3))
    s = balanced_shares(K, kappa)
    torque = kappa * K * s
    assert np.allclose(torque[0], torque[1], rtol=1e-14)
    assert np.allclose((s * K).sum(axis=0), K.sum(axis=0), rtol=1e-14)
    equal = np.array([[10.0], [10.0]])
    assert balanced_shares(equal, np.array([[0.7], [0.7]])).tolist() == [[1.0], [1.0]]
    assert np.allclose(balanced_shares(equal, np.array([[0.5], [1.5]])), [[1.5], [0.5]])


def test_equal_travel_shares_put_the_torques_in_inverse_proportion_to_the_springs():
    """'travel': K_bar_1 tau_1 = K_bar_2 tau_2 with tau_i = kappa_i K_bar_hat_i s_i, so the
    windup the one left adds when the other fails, tau_k / K_bar_i, is tau_T / (K_bar_1 +
    K_bar_2) for either; the model's sum kept; equal springs give the paper's split."""
    rng = np.random.default_rng(8)
    K = rng.uniform(5.0, 20.0, (2, 3))
    kappa = rng.uniform(0.5, 1.5, (2, 3))
    s = balanced_shares(K, kappa, 'travel')
    Kt = kappa * K
    tau = Kt * s
    assert np.allclose(Kt[0] * tau[0], Kt[1] * tau[1], rtol=1e-14)
    assert np.allclose(tau[1] / Kt[0], tau.sum(axis=0) / Kt.sum(axis=0), rtol=1e-14)
    assert np.allclose(tau[0] / Kt[1], tau.sum(axis=0) / Kt.sum(axis=0), rtol=1e-14)
    assert np.allclose((s * K).sum(axis=0), K.sum(axis=0), rtol=1e-14)
    equal = np.array([[10.0], [10.0]])
    assert np.allclose(balanced_shares(equal, np.array([[0.7], [0.7]]), 'travel'), 1.0,
                       rtol=1e-15)
    # a soft actuator 1 (K x0.5) and a stiff 2 (x1.5): torques 3 : 1 (equal torques: 1.5, 0.5)
    assert np.allclose(balanced_shares(equal, np.array([[0.5], [1.5]]), 'travel'),
                       [[1.8], [0.2]], rtol=1e-14)
    assert np.allclose(balanced_shares(np.array([[20.0], [10.0]]), np.ones((2, 1)), 'travel'),
                       [[0.5], [2.0]], rtol=1e-14)


@pytest.mark.parametrize('split', ['windup', 'Travel', 'travle'])
def test_balanced_shares_refuse_a_split_without_shares_and_name_it(split):
    with pytest.raises(ValueError, match=f"'torque' or 'travel', got '{split}'"):
        balanced_shares(np.array([[10.0], [10.0]]), np.ones((2, 1)), split)


def test_the_base_is_returned_to_without_a_failure_and_left_for_the_failover():
    sched = ShareSchedule(np.array([[10.0], [10.0]]), 1.0)
    ok, failed = np.array([[False], [False]]), np.array([[False], [True]])
    sched.retarget(0.5, ok)
    assert sched.ramp is None                        # no base yet: the paper's split
    sched.set_base(np.array([[1.5], [0.5]]))
    sched.retarget(1.0, ok)
    assert sched.at(2.0)[0][:, 0].tolist() == [1.5, 0.5]
    sched.retarget(3.0, failed)                      # actuator 1 alone: K_bar_hat_T / K_bar_hat_1
    assert sched.at(4.0)[0][:, 0].tolist() == [2.0, 1.0]
    sched.retarget(5.0, ok)                          # restored: back to the base
    assert sched.at(6.0)[0][:, 0].tolist() == [1.5, 0.5]


@pytest.mark.parametrize('name', ['corner++-----+', 'corner-+++-+-+', 'corner+-----+-'])
def test_the_start_up_fit_finds_each_springs_stiffness(name):
    """Over the 1.3 s start-up of robust.yaml the fit of (2.2)-(2.3) gives K_bar_i / K_bar_hat_i
    within 1 % on corners whose springs are 0.5 and 1.5 x the model's, either way round; the
    shares then move to the equal-travel ones (its load_split) over failure_share_s."""
    p = corner(name)
    plant, law, _ = setup(dict(p, duration_s=3.0), CP)
    lockstep(plant, law, 3000, lambda *a: None)
    fit = law.motor_fit.kappa()
    assert np.allclose(fit, kappa_true(p), rtol=0.01), (fit, kappa_true(p))
    s = law.shares.at(3.0)[0]
    assert np.allclose(s, balanced_shares(law.Kbar, fit, 'travel'), rtol=1e-12)
    k = kappa_true(p)
    assert np.allclose(s * k * k, s[::-1] * k[::-1] * k[::-1], rtol=0.04)   # K_1 tau_1 = K_2 tau_2
    assert law.split_note.startswith('springs fitted from t = 0.000 s'), law.split_note
    assert 'equal travel' in law.split_note, law.split_note
    assert 'joint 1 over 1.3 s' in law.split_note, law.split_note   # taken at the window's end
    ratio, bound = law.motor_fit.relative()                  # the error within its bound
    assert (np.abs(ratio - kappa_true(p)) <= bound).all() and (bound < 0.5).all(), (ratio, bound)


def test_an_actuator_failed_in_the_window_leaves_its_joint_the_papers_split():
    """Actuator 2 failing at 0.6 s, inside the fit's window: its rows would fit a rotor driven
    by nothing, so the joint keeps kappa = 1 (s = 1 once restored) instead of a wrong split."""
    p = corner('corner++-----+')
    plant, law, _ = setup(dict(p, duration_s=2.0), CP)
    plant.request_fault(FaultAction(0.6, 0, 2, True))
    lockstep(plant, law, 2000, lambda *a: None)
    assert law.actuator_check.failed[:, 0].tolist() == [False, True]
    assert law.motor_fit.kappa().tolist() == [[1.0], [1.0]]
    assert 'not taken after 1.3 s (actuator 2 failed within the window)' in law.split_note, \
        law.split_note


def test_no_motion_is_no_fit_after_the_last_window():
    """Rotors at rest: the fit goes on past its window (singular), and after MAX_WINDOWS it is
    not taken."""
    fit = MotorFit(model_from_params(CP), 0.01, CP['T_m_bound_Nm'], [0.5, 0.5])
    X = np.zeros((6, 1))
    for k in range(12):
        fit.update(k * 1e-3, X, np.zeros((2, 1)), None)
    assert not fit.done and fit.kappa().tolist() == [[1.0], [1.0]]
    k = 12
    while not fit.done:
        fit.update(k * 1e-3, X, np.zeros((2, 1)), None)
        k += 1
    assert k - 1 == round(MAX_WINDOWS * 0.01 / 1e-3)
    assert fit.not_taken().tolist() == [[2], [2]] and fit.kappa().tolist() == [[1.0], [1.0]]


def test_a_fit_that_stays_wider_than_the_box_is_not_taken():
    """Rotors that barely move (windup 1e-4 rad, against T_m_bound 0.1 N m): the fit is not
    singular, but its bound stays far wider than the box, and after MAX_WINDOWS it is not
    taken, with that reason."""
    model = model_from_params(CP)
    fit = MotorFit(model, 0.05, CP['T_m_bound_Nm'], [0.5, 0.5])
    dt, k = 1e-3, 0
    while not fit.done:
        t = k * dt
        z = 1e-4 * np.sin(7.0 * t)
        w = 1e-4 * np.cos(3.0 * t)
        X = np.array([[0.0], [0.0], [z], [w], [z], [w]])
        fit.update(t, X, np.full((2, 1), 10.0 * z), None)
        k += 1
    assert fit.not_taken().tolist() == [[3], [3]], fit.not_taken()
    assert (fit.relative()[1] > 0.5).all()
    assert fit.kappa().tolist() == [[1.0], [1.0]]


def test_equal_travel_lets_a_soft_actuator_take_over_from_a_stiff_one_within_the_figures():
    """corner+++--+-+ (m, L, J_1 x1.5, soft K_1 x0.5, stiff K_2 x1.5, B_2 x1.5): with equal
    torques actuator 1 has to double its torque when actuator 2 fails at 3 s, a windup step of
    half the load over K_bar_1, and reaches the limit (until 3.2 s; 0.11 rad over [4, 10] s);
    with equal travel it carries 3/4 of the load before, the step is a quarter of the load over
    K_bar_1, and every figure holds (docs/design.md section 4, "Equal travel")."""
    p = corner('corner+++--+-+')
    torque = scenario(p, TORQUE, True)
    travel = scenario(p, CP, True)
    assert torque['last_at_limit_s'] > 3.0 and torque['max_e_4_10'] > 5e-2, torque
    assert travel['last_at_limit_s'] < 1.0 and travel['max_e_4_10'] <= 5e-2, travel


def test_equal_torques_keep_the_soft_actuator_off_the_limit_after_the_stiff_one_fails():
    """corner++-----+ (m, L x1.5, soft K_1 x0.5, stiff K_2 x1.5): with the paper's split actuator
    2 carries 3/4 of the load, and when it fails at 3 s u_m1 reaches the 50 N m limit (until
    3.28 s); with equal torques it stays off it after the start-up and the failure figure holds.
    Both with the model's mass at the box's centre (length_plan_mass_positions 0), as when the
    split was measured: with the default heaviest mass at 1.5 m the paper's split stays off
    the limit here too."""
    p = corner('corner++-----+')
    central = {'length_plan_mass_positions': [0.0, 0.0]}
    torque = scenario(p, dict(TORQUE, **central), True)
    windup = scenario(p, dict(WINDUP, **central), True)
    assert windup['last_at_limit_s'] > 3.0, windup
    assert torque['last_at_limit_s'] < 1.0 and torque['max_e_4_10'] <= 5e-2, torque


def test_torque_needs_the_shares_and_a_start_up():
    for bad in ({'failure_share_s': 0.0}, {'startup_s': 0.0}):
        with pytest.raises(ParameterError, match="'torque' and 'travel' need failure_share_s > 0"):
            validate(CONTROLLER_PARAMS, dict(CP, **bad))


def test_a_law_that_continues_the_run_keeps_its_own_copy_of_the_fit():
    """A run-time change in the fit's window: the new law takes the sums over, and the old law's
    one more step for the fade (core/transfer.py) does not add to them."""
    plant, old, _ = setup(dict(corner('corner++-----+'), duration_s=1.0), CP)
    lockstep(plant, old, 500, lambda *a: None)
    new = make_law(CP)
    assert new.continue_from(old)
    before = new.motor_fit._N.copy()
    plant.step(np.zeros(1), np.zeros(1))                 # the next sample
    old.step(plant.t, *plant.blocks())
    assert np.array_equal(new.motor_fit._N, before)
    assert not np.array_equal(old.motor_fit._N, before)


def test_a_fit_over_steady_tracking_goes_on_until_it_says_more_than_the_box():
    """A run-time switch from 'windup' to 'torque' at 2 s fits over steady tracking, where the
    rotor's acceleration and its windup move nearly in proportion: on random#00 the fit over
    the first 1.3 s is 19 and 29 % off, with bounds wider than the box's +/-50 % (its ratio,
    which is all the split uses, happened to be 7 % off). The window goes on until the bound is
    within the box; the fit then taken is within its bound of the plant's springs, and the
    shares move to equal torques."""
    p = next(p for n, p, _ in random_plants(PP, 20, 3, Box.from_params(CP)) if n == 'random#00')
    plant, first, _ = setup(dict(p, duration_s=10.0), WINDUP)
    law = SwitchingLaw(WINDUP, 2.0, {'load_split': 'torque'}, first=first)
    early = None

    def at_the_window(k, pl, out):
        nonlocal early
        fit = law.law.motor_fit
        if early is None and fit is not None and fit.t0 is not None and pl.t >= 3.3:
            early = fit._solve()[:2]                  # what the fit had at window_s
    lockstep(plant, law, 10000, at_the_window)
    law = law.law
    GK = np.array([[10.0], [10.0]])
    off = np.abs(early[0][:, 0] / GK - kappa_true(p))
    assert (off > 0.1).all() and (early[1][:, 0] / GK > 0.5).all(), early
    fit = law.motor_fit
    assert fit.done and fit.not_taken().tolist() == [[0], [0]]
    took = fit.decided_at.max() - fit.t0
    assert 1.3 < took < 10.0 * 1.3, took
    ratio, bound = fit.relative()
    assert (np.abs(ratio - kappa_true(p)) <= bound).all() and (bound <= 0.5).all(), (ratio, bound)
    assert np.allclose(law.shares.base, balanced_shares(law.Kbar, fit.kappa()), rtol=1e-12)
    assert 'equal torques' in law.split_note, law.split_note
    assert law.split_note.startswith('springs fitted from t = 2.000 s'), law.split_note
    assert f'joint 1 over {took:.3g} s' in law.split_note, law.split_note
