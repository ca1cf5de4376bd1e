"""The link loop of derivative_mode 'corrected', linearised: over which plants is it stable?

In 'corrected' mode the link level feeds forward M_hat (a - d) in w_hat_L (3.4), d the measured
link-acceleration residual: d = ddq - ddq_hat(z), ddq_hat the model acceleration (3.42) at the
measured windups. For a single link (V_m = 0) the model's gravity cancels, and

    1/2 u_L = z_bar + Delta,   z_bar = K_bar_T_hat^-1 (K_bar_1_hat z_1 + K_bar_2_hat z_2),
    Delta = (M_hat / K_bar_T_hat) (ddq_d + alpha de_L - ddq) + 1/2 S_L r_L + 1/2 k_I int e_L,

with S_L = du_L / d(dq) the link slope (:mod:`.sampled`). The windup target (3.7) is the measured
windup plus an increment: the link level is incremental, it integrates Delta through the windup
loop, which runs at omega = lambda_eta (k_eta gamma_2 plus the robust slope, :mod:`.sampled`).
With z following 1/2 u_L at the rate omega (z_dot = omega (1/2 u_L - z)) and M dq_ddot = K_bar_T z
about the trajectory, the tracking error e_L obeys

    s^3 (s + leak) + omega lambda [s^3 + (alpha + x) s^2 + x alpha s + C] = 0,
    x = 1/2 b_hat S_L,  C = 1/2 b_hat k_I_L,  b_hat = K_bar_T_hat / M_hat,

lambda = (K_bar_T / M) / b_hat the plant's link input gain over the model's. With both actuators
working, z_bar = z and leak = 0. After actuator 2 fails (the controller is not told) z_2 ~ 0, so
z_bar = K_bar_1_hat / K_bar_T_hat z_1, the windup loop leaks at omega K_bar_2_hat / K_bar_T_hat,
and lambda is that of actuator 1 alone, (K_bar_1 / M) / b_hat.

The bracket's cubic is Hurwitz for any positive gains, so the loop is stable for large lambda;
for small lambda (heavy link, soft springs) the integral C and the slope x must stay below what
omega lambda supports. Over the +/-50 % box lambda spans [0.148, 12] with both actuators and
[0.074, 6] after the failure. Checked against the batch simulator without any torque limit
(docs/design.md section 4): with the both-actuator form, robust.yaml's earlier gains (k_L 5,
cap 1, alpha 25, k_I_L 300) are stable only for lambda >= 0.219, and exactly the 16 corners with
lambda = 0.148 diverged with both actuators; at k_I_L 100, lambda >= 0.162: the same 16 diverged;
with the shipped gains, lambda >= 0.117: none did. The failure form is conservative (it puts the
earlier gains' bound at 0.331 where the simulation diverges at 0.074 and not at 0.22), so the
start-up check warns on the both-actuator form only.
"""
from __future__ import annotations

import numpy as np

MARGIN = 1.25       # the box's smallest lambda must be this factor above the stable bound
_RATIOS = np.geomspace(1e-3, 1e3, 601)


def characteristic(lam, omega: float, alpha: float, S_L: float, k_I: float,
                   b_hat: float, leak: float = 0.0) -> np.ndarray:
    """Coefficients (highest power first, last axis) of s^3 (s + leak) + omega lam [s^3 +
    (alpha + x) s^2 + x alpha s + C], x = b_hat S_L / 2, C = b_hat k_I / 2 (see the module
    docstring); lam a float or an array."""
    x = 0.5 * b_hat * S_L
    bracket = np.array([0.0, 1.0, alpha + x, x * alpha, 0.5 * b_hat * k_I])
    return (np.array([1.0, leak, 0.0, 0.0, 0.0])
            + (omega * np.asarray(lam, float))[..., None] * bracket)


def growth_rate(lam, omega: float, alpha: float, S_L: float, k_I: float, b_hat: float,
                leak: float = 0.0):
    """Largest real part of the roots of :func:`characteristic` [1/s] (> 0: unstable), for a
    float lam or an array of them (one eigenvalue call over their companion matrices). A zero
    constant term (k_I_L = 0: no integral state) drops the root at s = 0 it would give."""
    lams = np.atleast_1d(np.asarray(lam, float))
    coeffs = characteristic(lams, omega, alpha, S_L, k_I, b_hat, leak)
    if k_I == 0.0:
        coeffs = coeffs[:, :-1]
    deg = coeffs.shape[1] - 1
    companion = np.zeros((lams.size, deg, deg))
    companion[:, 0, :] = -coeffs[:, 1:] / coeffs[:, :1]
    companion[:, np.arange(1, deg), np.arange(deg - 1)] = 1.0
    rates = np.linalg.eigvals(companion).real.max(axis=1)
    return float(rates[0]) if np.ndim(lam) == 0 else rates


def smallest_stable_ratio(omega: float, alpha: float, S_L: float, k_I: float, b_hat: float,
                          leak: float = 0.0) -> float:
    """The smallest input-gain ratio lambda (on a log grid 1e-3 to 1e3, 601 points) from which
    on the loop is stable; inf if it is stable nowhere on the grid."""
    stable = growth_rate(_RATIOS, omega, alpha, S_L, k_I, b_hat, leak) < 0.0
    if not stable.any():
        return float('inf')
    first = int(np.argmax(stable))
    return float(_RATIOS[first]) if stable[first:].all() else float('inf')


def ratio_range(nominal, box, kbar_L: tuple, kbar_U: tuple,
                mass_scale: float = 1.0) -> tuple[float, float]:
    """(smallest, largest) lambda = (K_bar_T / M) / (K_bar_T_hat / M_hat) over the uncertainty
    ``box``, both actuators working, for the ``nominal`` model whose link mass is
    ``mass_scale`` times the box's centre (parameter model_mass_position); single links, where
    M / M_hat spans (1 -/+ u_m)(1 -/+ u_L)^2 / mass_scale exactly (the closed form of
    bounds.inertia_extremes). ``kbar_L``, ``kbar_U``: the box's K_bar bounds per actuator, per
    joint."""
    KT_hat = nominal.act1.K_bar + nominal.act2.K_bar
    m_lo = (1.0 - box.mass) * (1.0 - box.length) ** 2 / mass_scale
    m_hi = (1.0 + box.mass) * (1.0 + box.length) ** 2 / mass_scale
    lo = (np.asarray(kbar_L[0]) + np.asarray(kbar_L[1])) / KT_hat / m_hi
    hi = (np.asarray(kbar_U[0]) + np.asarray(kbar_U[1])) / KT_hat / m_lo
    return float(np.min(lo)), float(np.max(hi))


def largest_stable_k_I(lam_min: float, omega: float, alpha: float, S_L: float,
                       b_hat: float) -> float:
    """The largest k_I_L [1/s] for which the both-actuator loop is stable down to lam_min / MARGIN
    (bisection to 1 %); 0 if even k_I_L = 0 is not."""
    target = lam_min / MARGIN
    if smallest_stable_ratio(omega, alpha, S_L, 0.0, b_hat) > target:
        return 0.0
    lo, hi = 0.0, 1.0
    while smallest_stable_ratio(omega, alpha, S_L, hi, b_hat) <= target and hi < 1e6:
        lo, hi = hi, 2.0 * hi
    while hi - lo > 0.01 * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if smallest_stable_ratio(omega, alpha, S_L, mid, b_hat) <= target \
            else (lo, mid)
    return lo
