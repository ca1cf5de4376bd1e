"""The guarantee of Theorem 3.1, evaluated on a recorded run. ROS-free (numpy arrays in).

Two parts:

* **The envelope.** From the bounds and gains, lambda_1 (3.19), gamma_2 (3.16), lambda_3 (3.21)
  and epsilon (3.22) give Lemma A.1's bound (A.4) on ||x||, its looser form (3.36)-(3.37) of
  Remark 3.3, the bound (3.39) on ||e_L|| and the ultimate ball B_0 (3.35). Where the law
  caps the slope of its robust terms (``robust_slope_max`` s_j of ModelDerivativeLaw), Lemma
  B.1 holds with eps_j + rho_j^2 / s_j in place of eps_j (law.ModelDerivativeLaw.robust_term):
  epsilon then varies along the run, and the envelope here uses its maximum over the run,
  eps_bar = max_t [epsilon + sum_j rho_j(t)^2 / s_j], which keeps (A.3) true with a constant.

* **The assumption (3.18)** rho_L >= ||w_L||, rho_eta_i >= ||w_eta_i||, rho_pi_i >= ||w_pi_i||,
  with w_L (3.4), w_eta_i (3.10), w_pi_i (3.14) evaluated with the true plant, sample by
  sample. What the robust terms must dominate depends on the law:

  - ``'paper'`` (RobustLaw, derivative_mode 'zero'): the w's themselves. u_L, u_eta_i, u_mi
    are pure feedback k gamma_2 y + v (3.15), so the error system is (3.6), (3.9), (3.13).
  - ``'residual'`` (ModelDerivativeLaw, 'model' / 'corrected'): each control adds a nominal
    feedforward (law.py): u_L = 2 K_hat_T^-1 w_hat_L + k_TL^-1 (k_L gamma_2 r_L + 2 v_L),
    u_eta_i = 1/2 u_L_dot_hat + K_hat_i r_L + k_eta gamma_2 eta_i + v_eta_i,
    u_mi = w_hat_pi_i + k_pi gamma_2 Pi_i + v_pi_i. Substituted into (3.6), (3.9), (3.13) the
    error system keeps its form with w replaced by the residual, which is what v must
    dominate: w_L - 1/2 K_bar_T (u_L - u_L_fb), w_eta_i - (u_eta_i - u_eta_i_fb),
    w_pi_i - (u_mi - u_mi_fb), where *_fb is the feedback part (reconstructed from the recorded
    y, rho, gamma_2 with the law's own robust term: :func:`feedback_parts`).

  The torque the plant applies, tau_i (clipped at the limit, zero while failed), enters
  (3.13) instead of u_mi: J_i dPi_i/dt = w_pi_i - eta_i - tau_i. So the Pi_i residual is
  w_pi_i - tau_i + u_mi_fb in both cases; saturation and a failed actuator show as (3.18)
  failing for rho_pi_i, which is right: the theorem does not cover them.

  The rho's compared are the recorded ones, i.e. the law's own values (with the smooth norms
  (3.45) where the law uses them: rho_s >= rho (3.47)).

  Evaluation: w_eta_i and w_pi_i need u_L_dot and u_eta_i_dot along the true trajectory, which
  are taken as central differences of the recorded u_L, u_eta_i (both are functions of the
  state, continuous along it, Remark 3.1). w_L uses the identity (3.3),
  w_L = M(q) r_L_dot + V_m(q, dq) r_L + K_bar_1 z_1 + K_bar_2 z_2, with r_L_dot a central
  difference of the recorded r_L: it holds for whatever reference the law tracks (the
  start-up reference of ModelDerivativeLaw included), where (3.4) would need that reference's
  second derivative, which is not recorded. The link acceleration in (3.14) is the true
  plant's (3.42) with the true disturbance T_L. Differences at 1 kHz carry O(dt^2) error
  (and smear over one sample where a fault switches a torque).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .bounds import ModelBounds
from .law import ModelDerivativeLaw, RobustLaw


@dataclass(frozen=True)
class Constants:
    """The constants of Theorem 3.1 and Remark 3.3 for one configuration."""

    lambda_1: float       # (3.19)
    gamma_2: float        # (3.16), (3.20): the constant the law uses
    lambda_3: float       # (3.21)
    eps: float            # (3.22)
    alpha: float          # (3.2) [1/s]
    n: int                # number of joints, the factor n of (3.38)-(3.39)
    slope_max: tuple      # robust-term slope caps (link, eta, Pi); 0: none


def constants(bounds: ModelBounds, gains, n: int, slope_max=(0.0, 0.0, 0.0)) -> Constants:
    """lambda_1, gamma_2 from the bounds (3.19), (3.16); lambda_3 (3.21), epsilon (3.22)."""
    lam3 = min(0.5 * gains.k_L, *gains.k_eta, *gains.k_pi)                        # (3.21)
    eps = gains.eps_L + sum(gains.eps_eta) + sum(gains.eps_pi)                     # (3.22)
    return Constants(bounds.lambda_1, bounds.gamma_2, float(lam3), float(eps),
                     float(gains.alpha), int(n), tuple(float(s) for s in slope_max))


def eps_effective(c: Constants, rho_L: np.ndarray, rho_eta: np.ndarray,
                  rho_pi: np.ndarray) -> np.ndarray:
    """epsilon of Lemma B.1 at every sample: (3.22) plus rho_j^2 / s_j of each capped term.

    rho_L (N,), rho_eta and rho_pi (2, N); with no caps this is (3.22) at every sample.
    """
    s_L, s_eta, s_pi = c.slope_max
    out = np.full(np.shape(rho_L), c.eps)
    for rho, s, count in ((rho_L[None], s_L, 1), (rho_eta, s_eta, 2), (rho_pi, s_pi, 2)):
        if s > 0.0:
            out = out + np.sum(np.asarray(rho, float).reshape(count, -1) ** 2, axis=0) / s
    return out


def ultimate_ball(c: Constants, eps: float) -> float:
    """B_0 = sqrt(eps / (lambda_1 lambda_3)) (3.35): the ball ||x|| ends in."""
    return math.sqrt(eps / (c.lambda_1 * c.lambda_3))


def envelope_x(c: Constants, t: np.ndarray, x0: float, eps: float) -> np.ndarray:
    """Lemma A.1's bound (A.4) on ||x(t)||, t measured from the initial state x0 = ||x(0)||."""
    decay = np.exp(-c.lambda_3 * t)
    return np.sqrt(c.gamma_2 / c.lambda_1 * x0 ** 2 * decay
                   + eps / (c.lambda_1 * c.lambda_3) * (1.0 - decay))


def ab(c: Constants, x0: float, eps: float) -> tuple[float, float]:
    """a and b of (3.37)."""
    a = eps / (c.lambda_1 * c.lambda_3)
    return a, abs(c.gamma_2 / c.lambda_1 * x0 ** 2 - a)


def envelope_x_336(c: Constants, t: np.ndarray, x0: float, eps: float) -> np.ndarray:
    """Remark 3.3's bound (3.36): ||r_L(t)|| <= ||x(t)|| <= sqrt(a) + sqrt(b) exp(-lambda_3 t/2)."""
    a, b = ab(c, x0, eps)
    return math.sqrt(a) + math.sqrt(b) * np.exp(-0.5 * c.lambda_3 * t)


def envelope_e(c: Constants, t: np.ndarray, e0: float, x0: float, eps: float) -> np.ndarray:
    """The bound (3.39) on ||e_L(t)||, e0 = ||e_L(0)||, x0 = ||x(0)||.

    At 2 alpha = lambda_3 the last term is its limit n sqrt(b) t exp(-alpha t).
    """
    a, b = ab(c, x0, eps)
    n, al, l3 = c.n, c.alpha, c.lambda_3
    first = n * np.exp(-al * t) * e0 + n * math.sqrt(a) / al * (1.0 - np.exp(-al * t))
    if abs(2.0 * al - l3) < 1e-12 * max(al, l3):
        return first + n * math.sqrt(b) * t * np.exp(-al * t)
    decay = np.exp(-0.5 * l3 * t) - np.exp(-al * t)
    return first + 2.0 * n * math.sqrt(b) / (2.0 * al - l3) * decay


def e_L_ultimate(c: Constants, eps: float) -> float:
    """The limit of (3.39) as t -> inf: n sqrt(a) / alpha [rad]."""
    return c.n * math.sqrt(ab(c, 0.0, eps)[0]) / c.alpha


# --- the assumption (3.18) ---------------------------------------------------------------------

@dataclass
class Recorded:
    """Recorded samples k = 0..N-1 (the law's inputs and outputs), arrays over time first.

    q, dq (N, n); q_m, dq_m (2, N, n); r_L, u_L (N, n); eta, u_eta, Pi, u_m (2, N, n);
    tau: torque the plant applied over [t_k, t_k+1] (2, N, n); rho_L (N,), rho_eta, rho_pi
    (2, N); gamma_2 (N,).
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    q_m: np.ndarray
    dq_m: np.ndarray
    r_L: np.ndarray
    u_L: np.ndarray
    eta: np.ndarray
    u_eta: np.ndarray
    Pi: np.ndarray
    u_m: np.ndarray
    tau: np.ndarray
    rho_L: np.ndarray
    rho_eta: np.ndarray
    rho_pi: np.ndarray
    gamma_2: np.ndarray


def feedback_parts(law: ModelDerivativeLaw, rec: Recorded):
    """(u_L_fb (N, n), u_eta_fb (2, N, n), u_m_fb (2, N, n)): the feedback parts
    k gamma_2 y + v(y, rho) of the 'residual' law's u_L, u_eta_i, u_mi (3.15), from the recorded
    y, rho, gamma_2 with the law's own robust term (its slope cap and smooth norm included)."""
    g, g2 = law.gains, rec.gamma_2[:, None]
    s_L, s_eta, s_pi = law.slope_max
    uL = (g.k_L * g2 * rec.r_L
          + 2.0 * law.robust_term(rec.r_L, rec.rho_L, g.eps_L, s_L)) / law.kTL
    ue = np.stack([g.k_eta[i] * g2 * rec.eta[i]
                   + law.robust_term(rec.eta[i], rec.rho_eta[i], g.eps_eta[i], s_eta)
                   for i in (0, 1)])
    um = np.stack([g.k_pi[i] * g2 * rec.Pi[i]
                   + law.robust_term(rec.Pi[i], rec.rho_pi[i], g.eps_pi[i], s_pi)
                   for i in (0, 1)])
    return uL, ue, um


def w_terms(model, rec: Recorded, T_L: np.ndarray, T_m: np.ndarray):
    """w_L (3.4), w_eta_i (3.10), w_pi_i (3.14) of the true plant ``model`` (an RLFJModel) at
    every sample: (N, n), (2, N, n), (2, N, n). T_L (N, n), T_m (2, N, n): true disturbances.

    Time derivatives are central differences of the recorded signals (module docstring).
    """
    links, acts = model.links, (model.act1, model.act2)
    t, q, dq = rec.t, rec.q, rec.dq
    z = np.stack([rec.q_m[i] - q / acts[i].gamma for i in (0, 1)])               # (3.5)
    spring = acts[0].K_bar * z[0] + acts[1].K_bar * z[1]
    M = links.inertia_b(q)
    Vm = links.coriolis_b(q, dq)
    dr = np.gradient(rec.r_L, t, axis=0)
    w_L = (np.einsum('pij,pj->pi', M, dr) + np.einsum('pij,pj->pi', Vm, rec.r_L)
           + spring)                                                              # (3.3)-(3.4)
    duL = np.gradient(rec.u_L, t, axis=0)
    w_eta = np.stack([0.5 * duL + acts[i].K_bar * rec.r_L for i in (0, 1)])       # (3.10)
    ddq = links.forward_b(q, dq, spring - T_L)                                    # (3.42)
    w_pi = np.stack([acts[i].J * np.gradient(rec.u_eta[i], t, axis=0)
                     + acts[i].B * rec.dq_m[i] + acts[i].gamma * acts[i].K_bar * z[i]
                     + T_m[i] + rec.eta[i] + acts[i].J / acts[i].gamma * ddq
                     for i in (0, 1)])                                            # (3.14)
    return w_L, w_eta, w_pi


def residuals(model, rec: Recorded, T_L: np.ndarray, T_m: np.ndarray, law):
    """What v_L, v_eta_i, v_pi_i of ``law`` must dominate at every sample (module docstring).

    RobustLaw: the 'paper' case (u is all feedback); ModelDerivativeLaw: the 'residual' case.
    Returns w_L (N, n), w_eta (2, N, n), w_pi (2, N, n).
    """
    w_L, w_eta, w_pi = w_terms(model, rec, T_L, T_m)
    if isinstance(law, ModelDerivativeLaw):
        uL_fb, ue_fb, um_fb = feedback_parts(law, rec)
    elif isinstance(law, RobustLaw):
        uL_fb, ue_fb, um_fb = rec.u_L, rec.u_eta, rec.u_m
    else:
        raise TypeError(f'{type(law).__name__} has no guarantee (Theorem 3.1 is about the '
                        'robust law)')
    KT = model.act1.K_bar + model.act2.K_bar
    return (w_L - 0.5 * KT * (rec.u_L - uL_fb), w_eta - (rec.u_eta - ue_fb),
            w_pi - rec.tau + um_fb)


def assumption_holds(model, rec: Recorded, T_L: np.ndarray, T_m: np.ndarray,
                     law) -> dict[str, np.ndarray]:
    """Per sample, whether each inequality of (3.18) held: {'rho_L': (N,) bool, 'rho_eta_1',
    'rho_eta_2', 'rho_pi_1', 'rho_pi_2'}, plus the norms ('w_L', 'w_eta_1', ...) (N,)."""
    w_L, w_eta, w_pi = residuals(model, rec, T_L, T_m, law)
    out = {}
    norms = {'L': (np.linalg.norm(w_L, axis=-1), rec.rho_L)}
    for i in (0, 1):
        norms[f'eta_{i + 1}'] = (np.linalg.norm(w_eta[i], axis=-1), rec.rho_eta[i])
        norms[f'pi_{i + 1}'] = (np.linalg.norm(w_pi[i], axis=-1), rec.rho_pi[i])
    for key, (w, rho) in norms.items():
        out[f'rho_{key}'] = rho >= w
        out[f'w_{key}'] = w
    return out
