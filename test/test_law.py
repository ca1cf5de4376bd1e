"""The robust law (3.1)-(3.17) and its bounding functions (3.18), without ROS."""
import numpy as np
import pytest

from rlfj_control.core import bounds as bnd
from rlfj_control.core.config import node_params
from rlfj_control.core.law import RobustLaw, _robust_term
from rlfj_control.core.model import model_from_params
from rlfj_control.core.norms import euclid, smooth_m, smooth_s

from conftest import CONFIG

RNG = np.random.default_rng(7)


@pytest.fixture
def cparams():
    return node_params(CONFIG / 'paper.yaml', 'controller')


def random_state(scale=1.0):
    return [RNG.normal(size=1) * scale for _ in range(6)]


def test_law_is_the_papers_cascade(cparams):
    """Re-derive each level from the previous one and the paper's formulas."""
    law = RobustLaw.from_params(cparams)
    t = 0.7
    q, dq, qm1, dqm1, qm2, dqm2 = random_state()
    out = law.step(t, q, dq, qm1, dqm1, qm2, dqm2)
    alpha = cparams['alpha_per_s']
    q_d, dq_d = np.sin(t) + np.pi / 2, np.cos(t)
    assert np.allclose(out.e_L, q_d - q) and np.allclose(out.de_L, dq_d - dq)      # (3.1)
    assert np.allclose(out.r_L, alpha * out.e_L + out.de_L)                        # (3.2)
    b = law.bounds
    assert b.kbar_TL == pytest.approx(10.0)      # 2 x 10 N m/rad x 0.5, (2.10)
    assert out.gamma_2 == pytest.approx(0.5 * 1.5 ** 3)   # m_U = m L^2 x 1.5^3, (3.16)
    rho = out.rho_L
    v_L = 2 * out.r_L * rho ** 2 / (rho * euclid(out.r_L) + cparams['eps_L'])    # (3.17)
    assert np.allclose(out.u_L, (cparams['k_L'] * out.gamma_2 * out.r_L + v_L) / 10.0)  # (3.15)
    for i, (qm, dqm) in enumerate(((qm1, dqm1), (qm2, dqm2))):
        assert np.allclose(out.eta[i], out.u_L / 2 - (qm - q))                     # (3.7)
        assert np.allclose(out.Pi[i], out.u_eta[i] - (dqm - dq))                   # (3.11)
    x = np.concatenate((out.r_L, *out.eta, *out.Pi))
    assert out.x_norm == pytest.approx(np.linalg.norm(x))


@pytest.mark.parametrize('smooth', [False, True])
def test_robust_terms_satisfy_lemma_b1(cparams, smooth):
    """rho ||y|| - y^T v <= eps for every robust term: the step from (B.3) to (B.5)."""
    law = RobustLaw.from_params(dict(cparams, smooth_norms=smooth, sigma=1e-3))
    g = law.gains
    for _ in range(200):
        out = law.step(RNG.uniform(0, 10), *random_state(RNG.choice([1e-3, 1.0, 30.0])))
        v_L = out.u_L * law.bounds.kbar_TL - g.k_L * out.gamma_2 * out.r_L
        assert_b1(out.rho_L, out.r_L, v_L / 2, g.eps_L)
        for i in (0, 1):
            assert_b1(out.rho_eta[i], out.eta[i],
                      out.u_eta[i] - g.k_eta[i] * out.gamma_2 * out.eta[i], g.eps_eta[i])
            assert_b1(out.rho_pi[i], out.Pi[i],
                      out.u_m[i] - g.k_pi[i] * out.gamma_2 * out.Pi[i], g.eps_pi[i])


def assert_b1(rho, y, v, eps):
    """rho ||y|| - y^T v <= eps, up to the rounding of the two large products."""
    big = rho * euclid(y)
    assert big - y @ v <= eps + 1e-12 * big


def test_smooth_norms_order_and_inequality_348():
    sigma, eps = 1e-2, 0.1
    ns, nm = smooth_s(sigma), smooth_m(sigma)
    for _ in range(500):
        y = RNG.normal(size=3) * RNG.choice([1e-4, 1.0, 100.0])
        assert ns(y) >= euclid(y) >= nm(y)                                         # (3.46)
        rho, rho_s, rho_m = 2.0, 2.0 + 1e-3, 2.0 - 1e-3                           # (3.47)
        smooth = y @ _robust_term(y, rho_s, rho_m, nm(y), eps)
        plain = y @ _robust_term(y, rho, rho, euclid(y), eps)
        assert smooth >= plain - 1e-12                                             # (3.48)


def box_plants(nominal_params, count):
    """Plants with every uncertain parameter drawn inside +/-50 % of nominal."""
    for _ in range(count):
        p = dict(nominal_params)
        for name in ('link_mass_kg', 'link_length_m', 'J1_kgm2', 'J2_kgm2', 'B1_Nms_per_rad',
                     'B2_Nms_per_rad', 'K1_Nm_per_rad', 'K2_Nm_per_rad'):
            p[name] = [v * RNG.uniform(0.5, 1.5) for v in p[name]]
        yield model_from_params(p)


def test_bounding_functions_bound_w_for_plants_in_the_box(cparams):
    """(3.18): rho_L >= ||w_L|| (3.4) and rho_pi_i >= ||w_pi_i|| (3.14, u_eta_dot = 0)."""
    law = RobustLaw.from_params(cparams)
    alpha = cparams['alpha_per_s']
    for true in box_plants(cparams, 50):
        q, dq, qm1, dqm1, qm2, dqm2 = random_state(3.0)
        t = RNG.uniform(0, 10)
        out = law.step(t, q, dq, qm1, dqm1, qm2, dqm2)
        T_L, T_m = RNG.uniform(-0.1, 0.1, size=2)
        M = true.links.inertia(q)
        _, _, ddq_d, _ = law.trajectory(t)
        G = true.links.gravity_torque(q)
        w_L = M @ (ddq_d + alpha * out.de_L) + G + T_L                            # (3.4)
        assert out.rho_L >= np.linalg.norm(w_L) * (1 - 1e-12)
        z = true.windup(q, qm1, qm2)
        acc = np.linalg.solve(M, true.act1.K_bar * z[0] + true.act2.K_bar * z[1] - G - T_L)
        for i, (act, dqm) in enumerate(((true.act1, dqm1), (true.act2, dqm2))):
            w_pi = (act.B * dqm + act.gamma * act.K_bar * z[i] + T_m + out.eta[i]
                    + act.J / act.gamma * acc)                                    # (3.14)
            assert out.rho_pi[i] >= np.linalg.norm(w_pi) * (1 - 1e-12)
            w_eta = act.K_bar * out.r_L                                           # (3.10)
            assert out.rho_eta[i] >= np.linalg.norm(w_eta) * (1 - 1e-12)


def test_bounds_are_the_box_extremes(cparams):
    b = bnd.model_bounds(model_from_params(cparams), bnd.Box.of(0.5), 0.1, 0.1)
    assert b.m_U == pytest.approx(1.5 ** 3) and b.m_L == pytest.approx(0.5 ** 3)
    assert b.lambda_1 == pytest.approx(0.5 * 0.125)                               # (3.19)
    assert b.gravity_bound(np.array([np.pi / 2]))[0] == pytest.approx(9.8 * 1.5 ** 2)
