"""Model-recovery anti-windup (rlfj_control/core/anti_windup.py, parameter anti_windup): it
leaves an unsaturated run bit for bit as it was, keeps random#15 (the worst random plant of
check_issue3 before the length measurement, which robust.yaml's law without it loses through
the limit) from running away, batches like
a single run, and is refused without a command limit. After the actuator check finds actuator
2 failed, its deficits are not counted and K is the gain of actuator 1 alone."""
import numpy as np
import pytest

from rlfj_control.core.anti_windup import ModelRecoveryAntiWindup, linearised_model, recovery_model
from rlfj_control.core.bounds import Box
from rlfj_control.core.config import node_params
from rlfj_control.core.model import model_from_params
from rlfj_control.core.params import CONTROLLER_PARAMS, UNCERTAIN, ParameterError, validate
from rlfj_sim.batch import plants_params
from rlfj_sim.check_issue3 import RANDOM_PLANTS, SEED, random_plants
from rlfj_sim.offline import setup, simulate

from conftest import CONFIG

PP = node_params(CONFIG / 'robust.yaml', 'plant')
#: robust.yaml without its link-length measurement, under which random#15 saturates (with it,
#: random#15 meets every figure: the anti-windup is shown where the limit bites)
CP = dict(node_params(CONFIG / 'robust.yaml', 'controller'), identify_link_length=False)


def worst_random_plant():
    """check_issue3's random#15 (seed 3): m x1.45, L x1.34, J x1.24 / 1.31."""
    return random_plants(PP, RANDOM_PLANTS, SEED, Box.from_params(CP))[15]


def test_robust_config_uses_it_and_the_rule_needs_a_command_limit():
    assert CP['anti_windup'] is True and min(CP['command_limit_Nm']) > 0.0
    with pytest.raises(ParameterError, match=r"'anti_windup' = True .*command_limit_Nm > 0"):
        validate(CONTROLLER_PARAMS, dict(CP, command_limit_Nm=[50.0, 0.0]))
    with pytest.raises(ValueError, match='command limit > 0 N m'):
        ModelRecoveryAntiWindup(model_from_params(CP), [1.5], 1e-3, [0.0, 50.0])


def test_the_linearised_chain_is_the_models_and_the_lqr_gain_stabilises_it():
    """(2.1)-(2.3) of the nominal single link at q = pi/2 (sin convention: no gravity
    stiffness there), and eig(A - B K) in the left half-plane."""
    model = model_from_params(CP)
    A, B = linearised_model(model, [np.pi / 2])
    M, K1, K2, J1, B1 = 1.0, 10.0, 10.0, 1.0, 1.0       # (5.1)
    assert A[1, 0] == pytest.approx(-(K1 + K2) / M, abs=1e-6)
    assert A[1, 2] == pytest.approx(K1 / M, abs=1e-6) and A[3, 3] == pytest.approx(-B1 / J1)
    assert A[3, 0] == pytest.approx(K1 / J1, abs=1e-6) and B[3, 0] == 1.0 and B[5, 1] == 1.0
    aw = ModelRecoveryAntiWindup(model, [np.pi / 2], 1e-3, [50.0, 50.0])
    assert np.max(np.abs(np.linalg.eigvals(aw.Ad))) < 1.0


def test_the_copy_has_the_heaviest_link_and_a_failed_channel_leaves_b_and_k():
    """recovery_model: m and L at +50 % (inertia x3.375); the gains of actuator 1 alone have a
    zero row for actuator 2, take no deficit through it and still recover (|eig| < 1)."""
    heavy = recovery_model(CP)
    assert heavy.links.mass[0] == pytest.approx(1.5) and heavy.links.length[0] == pytest.approx(1.5)
    A, _ = linearised_model(heavy, [np.pi / 2])
    assert A[1, 0] == pytest.approx(-20.0 / 3.375, rel=1e-6)
    aw = ModelRecoveryAntiWindup(heavy, [np.pi / 2], 1e-3, [50.0, 50.0])
    K, Ad, Bd = aw.gains(0b01)                       # channel 0 (u_1) delivers, u_2 does not
    assert np.all(K[1] == 0.0) and np.all(Bd[:, 1] == 0.0) and np.any(K[0] != 0.0)
    assert np.max(np.abs(np.linalg.eigvals(Ad))) < 1.0
    assert not np.any(aw.gains(0b00)[0])             # nothing left: no recovery


def test_a_run_that_never_reaches_the_limit_is_unchanged_bit_for_bit():
    pp = dict(PP, duration_s=2.0)
    plain = simulate(pp, dict(CP, anti_windup=False))
    assert np.max(np.abs(plain.command)) < 50.0
    plant, law, steps = setup(pp, CP)
    with_aw = simulate(pp, CP)
    assert law.anti_windup is not None
    assert np.array_equal(with_aw.x, plain.x) and np.array_equal(with_aw.command, plain.command)
    assert np.array_equal(with_aw.e_L, plain.e_L)


def test_the_worst_random_plant_is_held_instead_of_running_away():
    """Without it the cascade's commands run away through the limit (check_issue3: 55.6 rad by
    10 s, 18.4 rad by 4 s); with it the link is within 0.1 rad of q_d over [1, 4] s, and e_L is
    the measured error."""
    name, pp, _ = worst_random_plant()
    assert name == 'random#15'
    pp = dict(pp, duration_s=4.0)
    runs = {w: simulate(pp, dict(CP, anti_windup=w)) for w in (False, True)}
    late = runs[False].t >= 1.0
    assert np.max(np.abs(runs[False].e_L[late])) > 5.0
    held = runs[True]
    assert np.max(np.abs(held.command)) == 50.0          # it did reach the limit
    assert np.max(np.abs(held.e_L[late])) < 0.1
    q_d = np.pi / 2 + np.sin(held.t)                     # (5.2)
    assert np.allclose(held.e_L[:, 0], q_d - held.x[:, 0], atol=1e-12)


def test_a_batch_with_one_saturating_plant_equals_its_single_runs():
    _, heavy, _ = worst_random_plant()
    pp = dict(PP, duration_s=1.0)
    scales = np.stack([np.ones((8, 1)),
                       np.array([[heavy[k][0] / PP[k][0]] for k in UNCERTAIN])])
    batch = simulate(plants_params(pp, scales), CP, batch_shape=(2,))
    for k, plant in enumerate((pp, dict(heavy, duration_s=1.0))):
        one = simulate(plant, CP)
        assert np.max(np.abs(one.x - batch.x[:, k])) <= 1e-9
        assert np.max(np.abs(one.command - batch.command[:, k])) <= 1e-6
    assert np.max(np.abs(batch.command[:, 1])) == 50.0


def test_a_law_built_again_on_the_same_copy_shares_its_read_only_gains_and_a_new_copy_does_not():
    """recovery_gains is kept per (A, B, channels, dt): a gain change (alpha) builds the law
    again on the same copy and gets the very same K, Ad, Bd; a change of the model (the link
    mass) gets those of its own copy, equal to a fresh solve of the Riccati equation."""
    from rlfj_control.core.anti_windup import recovery_gains
    from rlfj_control.core.law import build_law
    first = build_law(CP).anti_windup
    again = build_law(dict(CP, alpha_per_s=CP['alpha_per_s'] - 1.0)).anti_windup
    assert all(a is b for a, b in zip((first.K, first.Ad, first.Bd),
                                      (again.K, again.Ad, again.Bd)))
    assert not any(a.flags.writeable for a in (first.K, first.Ad, first.Bd))
    heavier = build_law(dict(CP, link_mass_kg=[1.2])).anti_windup
    assert not np.array_equal(heavier.K, first.K)
    fresh = recovery_gains.__wrapped__(heavier.A.tobytes(), heavier.B.tobytes(), 1, 0b11,
                                       heavier.dt)
    for cached, solved in zip((heavier.K, heavier.Ad, heavier.Bd), fresh):
        assert np.array_equal(cached, solved)
