"""Issue 3 core pieces without ROS: 'model' derivative mode, start-up reference, robust-term
cap, residual bounds, sampled-data check, baseline law, make_law, the 2-link arm (fast)."""
import numpy as np
import pytest

from rlfj_control.core import bounds as bnd
from rlfj_control.core.config import node_params
from rlfj_control.core.law import (BaselineLaw, ModelDerivativeLaw, RobustLaw, _cutoff,
                                   _soft_limit, make_law)
from rlfj_control.core.model import TwoLink, model_from_params
from rlfj_control.core.params import UNCERTAIN
from rlfj_control.core.sampled import sampled_data_warnings
from rlfj_sim.offline import simulate

from conftest import CONFIG
from test_link_loop import EARLIER_ROBUST_GAINS

RNG = np.random.default_rng(11)


@pytest.fixture
def tuned():
    return node_params(CONFIG / 'tuned.yaml', 'controller')


@pytest.fixture
def paper():
    return node_params(CONFIG / 'paper.yaml', 'controller')


def test_make_law_selects_by_law_and_derivative_mode(paper, tuned):
    assert type(make_law(paper)) is RobustLaw
    assert type(make_law(tuned)) is ModelDerivativeLaw
    assert type(make_law(dict(tuned, law='pd_gravity'))) is BaselineLaw


def test_model_mode_tracks_exactly_without_disturbances(tuned):
    """Nominal plant, no disturbances: with the derivatives computed the cascade is exact, so
    after the start-up the error is at the level of the finite differences."""
    pp = node_params(CONFIG / 'tuned.yaml', 'plant')
    pp.update(duration_s=1.3, T_L_amplitude_Nm=0.0, T_m_amplitude_Nm=0.0)
    tr = simulate(pp, tuned)
    late = tr.t >= 1.1
    assert np.max(np.abs(tr.e_L[late])) < 2e-5
    assert np.max(np.abs(tr.applied)) < 50.0


def test_startup_reference_starts_the_cascade_at_rest(tuned):
    """Zero windup under full gravity: eta_i and Pi_i start at ~0, and nothing is commanded
    beyond the limit at the first sample."""
    law = make_law(tuned)
    q, dq = np.array([np.pi / 2]), np.array([1.0])
    out = law.step(0.0, q, dq, q.copy(), dq.copy(), q.copy(), dq.copy())
    assert np.max(np.abs(out.e_L)) == 0.0
    for i in (0, 1):
        assert abs(out.eta[i][0]) < 1e-9 and abs(out.Pi[i][0]) < 1e-3
        assert abs(out.u_m[i][0]) < 50.0


def test_corrected_re_plan_at_the_second_sample_gives_no_kick():
    """config/robust.yaml re-plans the start-up at the second sample, when the link has
    already fallen for a millisecond (de_L != 0): the command moves smoothly through it (it
    jumped by 246 N m when the cutoff was clipped before the start-up's first instant)."""
    from rlfj_sim.offline import setup
    pp = node_params(CONFIG / 'robust.yaml', 'plant')
    cp = node_params(CONFIG / 'robust.yaml', 'controller')
    plant, law, _ = setup(pp, cp)
    u = []
    for _ in range(5):
        out = law.step(plant.t, *plant.blocks())
        u.append(out.u_m[0][0])
        plant.step(out.u_m[0], out.u_m[1])
    assert law._replanned and law._t0 == pytest.approx(1e-3)
    assert np.max(np.abs(np.diff(u))) < 1.0


def test_cutoff_is_c4_and_its_derivatives_are_consistent():
    s = np.linspace(0.0, 1.0, 2001)
    f0, f1, f2 = _cutoff(s)
    assert f0[0] == 1.0 and f1[0] == 0.0 and abs(f0[-1]) < 1e-15
    assert np.allclose(np.gradient(f0, s)[5:-5], f1[5:-5], atol=1e-4)
    assert np.allclose(np.gradient(f1, s)[5:-5], f2[5:-5], atol=1e-3)
    assert abs(f2[-1]) < 1e-12 and np.all(_cutoff(np.array([1.5]))[0] == 0.0)


def test_soft_limit_bounds_and_is_near_identity_inside():
    x = np.linspace(-50, 50, 1001)
    y = _soft_limit(x, 3.0)
    assert np.all(np.abs(y) < 3.0) and np.all(np.sign(y) == np.sign(x))
    small = np.abs(x) <= 0.5
    assert np.allclose(y[small], x[small], rtol=2e-3)
    assert np.array_equal(_soft_limit(x, 0.0), x)


def test_capped_robust_term_satisfies_lemma_b1_with_the_enlarged_epsilon(tuned):
    law = make_law(tuned)
    for _ in range(300):
        y = RNG.normal(size=(1, 2)) * RNG.choice([1e-3, 1.0, 30.0])
        rho, eps, cap = RNG.uniform(0.1, 100), RNG.uniform(0.01, 10), RNG.uniform(1, 100)
        v = law.robust_term(y, np.array([rho]), eps, cap)[0]
        slope0 = rho ** 2 / (eps + rho ** 2 / cap)
        assert slope0 <= cap
        assert rho * np.linalg.norm(y) - y[0] @ v <= eps + rho ** 2 / cap + 1e-9


def test_residual_bound_dominates_the_true_residual_over_the_box(tuned):
    nominal = model_from_params(tuned)
    rb = bnd.residual_bounds(nominal, bnd.Box.of(0.5), 0.1, 0.1)
    for _ in range(200):
        f = RNG.uniform(0.5, 1.5, size=2)
        true = nominal.links.with_params(nominal.links.mass * f[0], nominal.links.length * f[1])
        q, dq, v, a = (RNG.normal(size=(1, 1)) * 3 for _ in range(4))
        res = true.mv_b(q, dq, v, a) - nominal.links.mv_b(q, dq, v, a)
        assert np.linalg.norm(res) <= bnd.link_residual(nominal.links, rb, q, dq, v, a, 1e-6)[0]


@pytest.mark.parametrize('position', [1.0, -0.6, 2.0])
def test_model_mass_position_moves_the_model_not_the_box(tuned, position):
    """model_mass_position: every law's model takes the mass link_mass_kg (1 + position u);
    the bounds stay those of the box around link_mass_kg, and the residual bound, now of the
    moved model, still dominates the true residual over that box (which the moved model's
    own +/-50 % would not: its lightest link is 1.5 x 0.5 = 0.75 kg at position 1)."""
    from rlfj_control.core.law import bounds_from_params, law_model_from_params
    moved = dict(tuned, model_mass_position=position)
    want = 1.0 + 0.5 * position
    for cls in (RobustLaw, ModelDerivativeLaw, BaselineLaw):
        assert float(cls.from_params(moved).nominal.links.mass[0]) == pytest.approx(want)
    law, centre = ModelDerivativeLaw.from_params(moved), ModelDerivativeLaw.from_params(tuned)
    for field in ('m_U', 'm_L', 'g_U', 'kbar_TL', 'gamma_2'):
        assert getattr(law.bounds, field) == pytest.approx(getattr(centre.bounds, field))
    assert bounds_from_params(moved).m_U == pytest.approx(3.375)
    model = law_model_from_params(moved)
    # m L^2 over the box of mass and length: [0.5 x 0.25, 1.5 x 2.25]
    assert law.rbounds.delta_theta[0] == pytest.approx(max(3.375 - want, want - 0.125))
    for f, g in ((0.5, 1.0), (1.5, 1.0), (0.5, 0.5), (1.5, 1.5)):
        true = model.links.with_params([f], [g])
        for _ in range(50):
            q, dq, v, a = (RNG.normal(size=(1, 1)) * 3 for _ in range(4))
            res = true.mv_b(q, dq, v, a) - model.links.mv_b(q, dq, v, a)
            bound = bnd.link_residual(model.links, law.rbounds, q, dq, v, a, 1e-6)[0]
            assert np.linalg.norm(res) <= bound


def test_known_parameters_tighten_the_bounds_and_the_plants_drawn(tuned):
    """uncertain_parameters without the link length and K_2: those bounds are the nominal
    values, the others keep +/-50 %; the random plants and corners of check_issue3 and the batch
    draws hold them at nominal, and the residual bound still dominates the true residual."""
    from rlfj_sim.batch import sample_plants
    from rlfj_sim.check_issue3 import corner_plants, random_plants
    known = ('link_length_m', 'K2_Nm_per_rad')
    p = dict(tuned, uncertain_parameters=[k for k in UNCERTAIN if k not in known])
    box = bnd.Box.from_params(p)
    nominal = model_from_params(p)
    b = bnd.model_bounds(nominal, box, 0.1, 0.1)
    assert (b.m_L, b.m_U) == pytest.approx((0.5, 1.5))           # m L^2 with L exact
    assert float(b.g_U[0]) == pytest.approx(1.5 * 9.8)
    assert float(b.kbar_L[1][0]) == float(b.kbar_U[1][0]) == 10.0
    assert (float(b.kbar_L[0][0]), float(b.kbar_U[0][0])) == (5.0, 15.0)
    assert b.kbar_TL == pytest.approx(15.0)
    full = bnd.model_bounds(nominal, bnd.Box.of(0.5), 0.1, 0.1)
    assert (full.m_L, full.m_U, full.kbar_TL) == pytest.approx((0.125, 3.375, 10.0))
    rb = bnd.residual_bounds(nominal, box, 0.1, 0.1)
    assert rb.dKbar[1][0] == 0.0 and rb.rel_K == 0.5
    for _ in range(200):
        true = nominal.links.with_params(nominal.links.mass * RNG.uniform(0.5, 1.5),
                                         nominal.links.length)
        q, dq, v, a = (RNG.normal(size=(1, 1)) * 3 for _ in range(4))
        res = true.mv_b(q, dq, v, a) - nominal.links.mv_b(q, dq, v, a)
        assert np.linalg.norm(res) <= bnd.link_residual(nominal.links, rb, q, dq, v, a, 1e-6)[0]
    pp = node_params(CONFIG / 'tuned.yaml', 'plant')
    corners = corner_plants(pp, box)
    assert len(corners) == 2 ** 6 and len({name for name, _, _ in corners}) == 64
    assert all(name[6 + 1] == '0' and name[6 + 7] == '0' for name, _, _ in corners)
    drawn = random_plants(pp, 5, 3, box) + corners
    assert all(plant[k] == pp[k] for _, plant, _ in drawn for k in known)
    assert all(plant['link_mass_kg'] != pp['link_mass_kg'] for _, plant, _ in drawn)
    scales = sample_plants(1, 6, 2, box)
    assert np.all(scales[:, [1, 7]] == 1.0) and np.all(scales[1:, [0, 2, 3, 4, 5, 6]] != 1.0)
    with pytest.raises(ValueError, match='unknown parameter.*mass.*one of link_mass_kg'):
        bnd.Box.of(0.5, ['mass'])


def test_sampled_data_check_flags_the_paper_and_passes_tuned(paper, tuned):
    w = sampled_data_warnings(paper)
    assert any(x.startswith('L level, nominal model') and 'eps_L >=' in x for x in w)
    assert any(x.startswith('pi_1 level, nominal model') and 'eps_pi[0] >=' in x for x in w)
    assert any("derivative_mode 'zero'" in x for x in w)
    assert not [x for x in sampled_data_warnings(tuned) if 'nominal model' in x]
    assert sampled_data_warnings(dict(tuned, law='pd_gravity')) == []
    slow = sampled_data_warnings(dict(tuned, rate_hz=200.0))
    assert any('rate_hz >=' in x and 'nominal model' in x for x in slow)


def test_sampled_check_takes_the_arms_light_inertia_direction():
    """The 2-link arm's link loop is fastest along M's light eigen-direction (lambda_min 0.113
    against 2.83): the link gains of e978bcb (k_L 39, cap 50) chattered at period 2 at 1 kHz and
    must be flagged at the nominal model; config/two_link.yaml must not be."""
    arm = node_params(CONFIG / 'two_link.yaml', 'controller')
    assert not [x for x in sampled_data_warnings(arm) if 'nominal model' in x]
    old = dict(arm, k_L=39.0, robust_slope_max=[50.0, 50.0, 50.0], alpha_per_s=25.0, sigma=1e-2)
    w = sampled_data_warnings(old)
    assert any(x.startswith('L level, nominal model') for x in w)
    assert any(x.startswith('rotor 1 velocity, nominal model') for x in w)


def test_baseline_is_motor_pd_plus_gravity_split_equally(tuned):
    p = dict(tuned, law='pd_gravity', pd_kp=[100.0], pd_kd=[10.0], command_limit_Nm=[0.0, 0.0])
    law = make_law(p)
    q, dq = np.array([1.2]), np.array([0.3])
    qm, dqm = np.array([1.5]), np.array([0.4])
    out = law.step(0.5, q, dq, qm, dqm, qm, dqm)
    q_d, dq_d = np.sin(0.5) + np.pi / 2, np.cos(0.5)
    theta_d = q_d + 9.8 * np.sin(q_d) / 20.0
    tau = 9.8 * np.sin(1.2) + 100 * (theta_d - 1.5) + 10 * (dq_d - 0.4)
    assert np.allclose(out.u_m[0], tau / 2) and np.allclose(out.u_m[1], tau / 2)
    assert np.isnan(out.rho_L) and np.all(out.eta[0] == 0)
    limited = make_law(dict(p, command_limit_Nm=[50.0, 40.0])).step(0.5, q, dq, qm, dqm, qm, dqm)
    assert tau / 2 > 50.0 and limited.u_m[0][0] == 50.0 and limited.u_m[1][0] == 40.0


# --- the 2-link arm ------------------------------------------------------------------------
def arm(convention='sin'):
    return TwoLink(np.array([1.0, 0.7]), np.array([1.0, 0.8]), 9.8, convention)


def test_two_link_property_1_inertia_symmetric_positive_definite_and_bounded():
    links = arm()
    m_L, m_U = bnd.inertia_extremes(links, bnd.Box.of(0.5))
    q = RNG.uniform(-np.pi, np.pi, size=(500, 2))
    for th in (links, links.with_params(links.mass * 0.5, links.length * 1.5)):
        M = th.inertia_b(q)
        assert np.allclose(M, np.transpose(M, (0, 2, 1)))
        ev = np.linalg.eigvalsh(M)
        assert np.all(ev > 0) and np.all(ev >= m_L - 1e-12) and np.all(ev <= m_U + 1e-12)


def test_two_link_property_2_skew_symmetry():
    links = arm()
    for _ in range(100):
        q, dq, x = RNG.normal(size=(3, 2)) * 2
        h = 1e-6
        M_dot = (links.inertia(q + h * dq) - links.inertia(q - h * dq)) / (2 * h)
        N = M_dot - 2 * links.coriolis(q, dq)
        assert abs(x @ N @ x) < 1e-7 * (1 + np.abs(N).max())
        assert np.allclose(N, -N.T, atol=1e-7)


@pytest.mark.parametrize('convention', ['sin', 'cos'])
def test_two_link_regressor_and_energy(convention):
    """Y theta = M a + V_m v + G; G is the gradient of the potential; the free arm conserves
    energy (which checks M, V_m and G together)."""
    links = arm(convention)
    q, dq, v, a = (RNG.normal(size=(5, 2)) for _ in range(4))
    assert np.allclose(links.regressor_b(q, dq, v, a) @ links.theta(),
                       links.mv_b(q, dq, v, a))
    f = np.sin if convention == 'sin' else np.cos
    F = (lambda x: -np.cos(x)) if convention == 'sin' else np.sin   # F' = f

    def potential(qq):
        m1, m2 = links.mass
        l1, l2 = links.length
        return 9.8 * ((m1 + m2) * l1 * F(qq[0]) + m2 * l2 * F(qq[0] + qq[1]))
    qq, h = np.array([0.3, -0.7]), 1e-6
    grad = [(potential(qq + h * e) - potential(qq - h * e)) / (2 * h) for e in np.eye(2)]
    assert np.allclose(grad, links.gravity_torque(qq), atol=1e-6)
    assert f is not None
    x = np.array([0.3, -0.7, 0.5, 1.0])

    def energy(x):
        return 0.5 * x[2:] @ links.inertia(x[:2]) @ x[2:] + potential(x[:2])
    e0, dt = energy(x), 1e-3
    for _ in range(2000):
        def rhs(y):
            return np.concatenate((y[2:], links.forward(y[:2], y[2:], np.zeros(2))))
        k1 = rhs(x)
        k2 = rhs(x + dt / 2 * k1)
        k3 = rhs(x + dt / 2 * k2)
        k4 = rhs(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert abs(energy(x) - e0) < 1e-6 * (1 + abs(e0))


def test_sampled_check_command_prints_rates_and_names_a_bad_file(capsys, tmp_path):
    from rlfj_control.core.sampled import main
    assert main([str(CONFIG / 'paper.yaml')]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0].startswith('L ') and 'warning:' in out
    assert main([str(tmp_path / 'missing.yaml')]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count('\n') == 0 and 'missing.yaml' in err


def test_corrected_mode_with_integral_keeps_an_off_nominal_plant_that_model_mode_loses():
    """config/robust.yaml (link-level observer of the measured acceleration residual, start-up
    planned at the second sample, k_I_L) against tuned.yaml on random plant #17 of
    check_issue3 (seed 3), 3 s, both actuators, +/-50 N m."""
    from rlfj_sim.check_issue3 import RANDOM_PLANTS, SEED, random_plants
    box = bnd.Box.from_params(node_params(CONFIG / 'tuned.yaml', 'controller'))
    name, plant, _ = random_plants(node_params(CONFIG / 'tuned.yaml', 'plant'), RANDOM_PLANTS,
                                   SEED, box)[17]
    plant = dict(plant, duration_s=3.0)
    errors = {}
    for config in ('tuned.yaml', 'robust.yaml'):
        trace = simulate(plant, node_params(CONFIG / config, 'controller'))
        errors[config] = float(np.max(np.abs(trace.e_L[trace.t >= 1.0])))
    assert errors['tuned.yaml'] > 1.0, errors             # lost (at the torque limit)
    assert errors['robust.yaml'] < 2e-2, errors


def test_command_limit_clips_the_commands_and_changes_nothing_applied():
    """tuned.yaml's command_limit_Nm [50, 50]: the failed actuator's command (the law is not
    told) stays at the rating instead of winding up to ~1e4 N m, and the run is the same."""
    from rlfj_sim.offline import paper_failure
    pp = node_params(CONFIG / 'tuned.yaml', 'plant')
    cp = node_params(CONFIG / 'tuned.yaml', 'controller')
    assert cp['command_limit_Nm'] == [50.0, 50.0]
    pp = dict(pp, duration_s=4.0)
    clipped = simulate(pp, cp, paper_failure(pp['joints']))
    free = simulate(pp, dict(cp, command_limit_Nm=[0.0, 0.0]), paper_failure(pp['joints']))
    assert np.max(np.abs(free.command[:, 1])) > 1000.0
    assert np.max(np.abs(clipped.command)) == 50.0
    assert np.array_equal(clipped.x, free.x) and np.array_equal(clipped.applied, free.applied)
    assert np.array_equal(clipped.command, np.clip(free.command, -50.0, 50.0))


def test_divergence_split_tells_an_unstable_loop_from_saturation():
    """check_issue3's split of the diverged plants: with robust.yaml's earlier link gains
    (k_I_L = 300 /s; both diverge with the limit), corner++------ (heavy link, soft springs,
    light rotors) diverges also without any torque limit, random#15 only with it. 4 s runs:
    both have diverged by then."""
    from rlfj_sim.check_issue3 import (RANDOM_PLANTS, SEED, corner_plants, random_plants,
                                       unlimited_split)
    pp = dict(node_params(CONFIG / 'robust.yaml', 'plant'), duration_s=4.0)
    cp = dict(node_params(CONFIG / 'robust.yaml', 'controller'), **EARLIER_ROBUST_GAINS,
              identify_link_length=False)   # the split was measured on the nominal model
    box = bnd.Box.from_params(cp)
    named = dict((n, (n, p, s)) for n, p, s in random_plants(pp, RANDOM_PLANTS, SEED, box)
                 + corner_plants(pp, box))
    unstable = unlimited_split(pp, cp, [named['corner++------']], 2)
    saturated = unlimited_split(pp, cp, [named['random#15']], 2)
    assert ': 1 diverge still' in unstable, unstable
    assert ': 0 diverge still' in saturated and '1 do not (saturation)' in saturated, saturated


def test_integral_gain_within_the_link_loop_bound_keeps_the_heavy_corners_stable():
    """docs/design.md section 4: in 'corrected' mode the link level integrates through the
    windup loop, and k_I_L against the link slope and alpha bounds the input-gain ratio lambda
    = (K_bar_T / M) / (K_bar_T_hat / M_hat) the loop stays stable for. Without any torque
    limit, 10 s: with the earlier gains (k_I_L = 300 /s) corner++------
    (lambda 0.148) diverges with both actuators and corner++-----+ (actuator 1, K x0.5, left
    alone after the failure: lambda 0.074) after actuator 2 fails; with robust.yaml's gains
    both stay within 2e-2 rad with both actuators and within 0.25 rad after the failure (stable
    but slow there: corner++-----+ 0.18 rad over [4, 10] s, 2.2e-2 over [27, 30] s)."""
    from rlfj_sim.check_issue3 import batch_pairs, corner_plants, diverged, without_torque_limit
    pp, cp = without_torque_limit(node_params(CONFIG / 'robust.yaml', 'plant'),
                                  node_params(CONFIG / 'robust.yaml', 'controller'))
    cp = dict(cp, identify_link_length=False)   # lambda against the nominal model's M_hat
    corners = [c for c in corner_plants(pp, bnd.Box.from_params(cp))
               if c[0] in ('corner++------', 'corner++-----+')]
    high = {r[0]: r for r in batch_pairs(pp, dict(cp, **EARLIER_ROBUST_GAINS), corners, 2)}
    shipped = {r[0]: r for r in batch_pairs(pp, cp, corners, 2)}
    assert diverged(*high['corner++------'][1:]), high['corner++------']
    assert high['corner++-----+'][1]['max_e_1_10'] < 2e-2 and diverged(*high['corner++-----+'][1:])
    for name, both, fail in shipped.values():
        assert not diverged(both, fail), name
        assert both['max_e_1_10'] < 2e-2 and fail['max_e_4_10'] < 0.25, (name, both, fail)


def test_true_model_split_reruns_with_the_plant_as_the_model():
    """check_issue3 --true-model: corner+++---+- (heavy link, J_1 heavy, K_1 stiff, K_2 soft),
    which robust.yaml fails, fails still with its own parameters as the model under the shared
    start-up plan, and meets every figure once the plan is made for it too; corner++++----
    (heavy link and rotors, soft springs; no input within the limit serves it) fails both ways."""
    from rlfj_sim.check_issue3 import corner_plants, true_model_split
    pp = node_params(CONFIG / 'robust.yaml', 'plant')
    cp = node_params(CONFIG / 'robust.yaml', 'controller')
    corners = [c for c in corner_plants(pp, bnd.Box.from_params(cp))
               if c[0] in ('corner+++---+-', 'corner++++----')]
    text = true_model_split(cp, corners, 2)
    assert text.endswith("with the true plant as the controller's model: 0 meet every figure; "
                         "with a start-up plan made for it as well (startup_plan's LP): 1; with "
                         'either, 1 meet and 1 fail still (corner++++----)'), text


def test_switched_split_names_what_a_model_switched_in_during_the_run_gains_and_loses():
    """check_issue3 --true-model-at 1.5: with the true plant switched in as the model at
    1.5 s (the run-time change, faded), the light-link corner+-+----+ that robust.yaml fails
    (at the limit right after the failure) meets every figure, and corner++-+-++-, which meets
    them without the switch, touches the limit at the switch."""
    from rlfj_sim.check_issue3 import corner_plants, switched_split
    pp = node_params(CONFIG / 'robust.yaml', 'plant')
    cp = node_params(CONFIG / 'robust.yaml', 'controller')
    corners = [c for c in corner_plants(pp, bnd.Box.from_params(cp))
               if c[0] in ('corner+-+----+', 'corner++-+-++-')]
    text = switched_split(cp, corners, ['corner++-+-++-'], 1.5, 2)
    assert text.endswith("1 of 2 meet every figure; gained ['corner+-+----+'], lost "
                         "['corner++-+-++-']"), text


def test_check_without_torque_limit_runs_every_plant_unclipped(capsys):
    """check_issue3 --no-torque-limit: the robust section's plants run with neither the plant's
    limit nor the command clip (random#00 of seed 3 then tracks: the check passes)."""
    from rlfj_sim.check_issue3 import main
    code = main(['--only', 'robust', '--robust-config', str(CONFIG / 'robust.yaml'),
                 '--plants', '1', '--no-corners', '--no-torque-limit'])
    out = capsys.readouterr().out
    assert 'WITHOUT any torque limit (plant or command clip)' in out
    assert 'diverge still' not in out and code == 0, out


def test_actuator_1_failing_mirrors_actuator_2_failing():
    """check_issue3 --failing-actuator 1: the law and the box are symmetric in the two
    actuators, so actuator 1 failing on a corner gives the figures of actuator 2 failing on its
    mirror (J, B and K of the actuators swapped). corner+++----+ (J_1 heavy, K_1 soft, K_2
    stiff) is one of the two that touch the limit just after the failure (until 3.13 s).
    Measured over 10 s: equal to 3e-8 relative (the sums' order); actuator 2 failing on the
    mirror corner gives 0.033 rad instead of 0.0096. Runs of 5 s here (max|e_L| over [4, 5] s)."""
    from rlfj_sim.check_issue3 import batch_pairs, corner_plants
    pp = dict(node_params(CONFIG / 'robust.yaml', 'plant'), duration_s=5.0)
    cp = node_params(CONFIG / 'robust.yaml', 'controller')
    named = {c[0]: c for c in corner_plants(pp, bnd.Box.from_params(cp))}
    (_, both2, fail2), = batch_pairs(pp, cp, [named['corner+++----+']], 1, failing_actuator=2)
    (_, both1, fail1), = batch_pairs(pp, cp, [named['corner++-+--+-']], 1, failing_actuator=1)
    assert both1['max_e_1_10'] == pytest.approx(both2['max_e_1_10'], rel=1e-6)
    assert fail1['max_e_4_10'] == pytest.approx(fail2['max_e_4_10'], rel=1e-6)
    assert 3.1 < fail1['last_at_limit_s'] == pytest.approx(fail2['last_at_limit_s'], abs=1e-9)


def test_failing_actuator_1_is_refused_with_the_bounds_of_actuator_2_failing(capsys):
    from rlfj_sim.check_issue3 import main
    with pytest.raises(SystemExit) as stop:
        main(['--only', 'robust', '--failing-actuator', '1', '--bound'])
    assert stop.value.code == 2
    assert '--failing-actuator 1 goes with none of --bound' in capsys.readouterr().err
