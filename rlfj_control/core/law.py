"""The robust control law (3.1)-(3.17) for two actuators per joint. ROS-free.

One call of :meth:`RobustLaw.step` maps one measured sample (t, q, dq, q_m1, dq_m1, q_m2, dq_m2)
to the two torque commands u_m1, u_m2 and every internal quantity the paper names. The ROS
controller node, the offline simulator and the tests all call this same method.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from . import bounds as bnd
from .model import model_from_params
from .norms import euclid, smooth_m, smooth_s
from .trajectory import Sinusoid


@dataclass(frozen=True)
class Gains:
    """Gains and epsilons of (3.2), (3.15), (3.17); index 0/1 is actuator 1/2."""

    alpha: float
    k_L: float
    k_eta: tuple
    k_pi: tuple
    eps_L: float
    eps_eta: tuple
    eps_pi: tuple


@dataclass
class LawOutput:
    """Everything one step of the law computes, named after the paper."""

    q_d: np.ndarray
    dq_d: np.ndarray
    e_L: np.ndarray        # (3.1)
    de_L: np.ndarray
    r_L: np.ndarray        # (3.2)
    u_L: np.ndarray        # (3.15)
    eta: tuple             # eta_i (3.7)
    u_eta: tuple           # u_eta_i (3.15)
    Pi: tuple              # Pi_i (3.11)
    u_m: tuple             # u_mi (3.15)
    rho_L: float           # (3.18)
    rho_eta: tuple
    rho_pi: tuple
    gamma_2: float         # (3.16)
    x_norm: float          # ||x||, x = [r_L, eta_1, eta_2, Pi_1, Pi_2]


def _robust_term(y: np.ndarray, rho_s: float, rho_m: float, ny_m: float, eps: float) -> np.ndarray:
    """y rho_s^2 / (rho_m ||y||_m + eps): the form of v_L, v_eta_i, v_pi_i (3.17), (3.44).

    With Euclidean norms rho_s = rho_m = rho and ||y||_m = ||y||, which is (3.17) itself.
    """
    return y * (rho_s * rho_s / (rho_m * ny_m + eps))


class RobustLaw:
    """u_m1, u_m2 from (3.15)-(3.17), with bounding functions from :mod:`.bounds`.

    ``derivative_mode='zero'`` is the paper's Section V simulation: u_L_dot = u_eta_dot = 0 in
    (3.10) and (3.14). With ``smooth_norms`` the robust terms use (3.44)-(3.45).
    """

    def __init__(self, nominal, bounds: bnd.ModelBounds, gains: Gains, trajectory: Sinusoid,
                 smooth_norms: bool = False, sigma: float = 1e-6):
        self.nominal = nominal
        self.bounds = bounds
        self.gains = gains
        self.trajectory = trajectory
        self.smooth_norms = smooth_norms
        if smooth_norms:
            self._norm_s, self._norm_m = smooth_s(sigma), smooth_m(sigma)
        else:
            self._norm_s = self._norm_m = euclid
        self._inv_gamma = (1.0 / nominal.act1.gamma, 1.0 / nominal.act2.gamma)

    @classmethod
    def from_params(cls, p: Mapping) -> 'RobustLaw':
        """Build from a validated controller parameter set (params.CONTROLLER_PARAMS)."""
        nominal = model_from_params(p)
        bounds = bnd.model_bounds(nominal, p['uncertainty'], p['T_L_bound_Nm'],
                                  p['T_m_bound_Nm'])
        gains = Gains(alpha=p['alpha_per_s'], k_L=p['k_L'], k_eta=tuple(p['k_eta']),
                      k_pi=tuple(p['k_pi']), eps_L=p['eps_L'], eps_eta=tuple(p['eps_eta']),
                      eps_pi=tuple(p['eps_pi']))
        arr = lambda name: np.asarray(p[name], dtype=float)  # noqa: E731
        traj = Sinusoid(arr('qd_amplitude_rad'), arr('qd_frequency_rad_s'), arr('qd_offset_rad'))
        return cls(nominal, bounds, gains, traj, p['smooth_norms'], p['sigma'])

    def _term(self, y: np.ndarray, rho_fn, eps: float) -> tuple[np.ndarray, float]:
        """Robust term of (3.17) / (3.44) for y, where rho_fn(norm) evaluates the bound."""
        if self.smooth_norms:
            rho_s, rho_m = rho_fn(self._norm_s), rho_fn(self._norm_m)
            return _robust_term(y, rho_s, rho_m, self._norm_m(y), eps), rho_s
        rho = rho_fn(euclid)
        return _robust_term(y, rho, rho, euclid(y), eps), rho

    def step(self, t: float, q, dq, q_m1, dq_m1, q_m2, dq_m2) -> LawOutput:
        """One sample of the law at time t [s] from measured link and rotor states."""
        g, b = self.gains, self.bounds
        q_d, dq_d, ddq_d, _ = self.trajectory(t)
        e_L = q_d - q                                                     # (3.1)
        de_L = dq_d - dq
        r_L = g.alpha * e_L + de_L                                        # (3.2)
        z = (q_m1 - q * self._inv_gamma[0], q_m2 - q * self._inv_gamma[1])          # (3.5)
        dz = (dq_m1 - dq * self._inv_gamma[0], dq_m2 - dq * self._inv_gamma[1])
        dq_m = (dq_m1, dq_m2)
        gamma_2 = b.gamma_2                                               # (3.16)

        acc_ref = ddq_d + g.alpha * de_L
        v_L, rho_L = self._term(r_L, lambda nrm: bnd.rho_L(b, q, acc_ref, nrm), g.eps_L)
        u_L = (g.k_L * gamma_2 * r_L + 2.0 * v_L) / b.kbar_TL            # (3.15), (3.17)

        eta, u_eta, Pi, u_m, rho_eta, rho_pi = [], [], [], [], [], []
        for i in (0, 1):
            eta_i = 0.5 * u_L - z[i]                                      # (3.7)
            v_eta, rho_e = self._term(eta_i, lambda nrm: bnd.rho_eta(b, i, r_L, nrm),
                                      g.eps_eta[i])
            u_eta_i = g.k_eta[i] * gamma_2 * eta_i + v_eta                # (3.15)
            Pi_i = u_eta_i - dz[i]                                        # (3.11)
            v_pi, rho_p = self._term(
                Pi_i, lambda nrm: bnd.rho_pi(b, i, q, dq_m[i], z, eta_i, nrm), g.eps_pi[i])
            u_m_i = g.k_pi[i] * gamma_2 * Pi_i + v_pi                     # (3.15)
            eta.append(eta_i), u_eta.append(u_eta_i), Pi.append(Pi_i), u_m.append(u_m_i)
            rho_eta.append(rho_e), rho_pi.append(rho_p)

        x_norm = math.sqrt(float(r_L @ r_L + sum(e @ e for e in eta) + sum(p @ p for p in Pi)))
        return LawOutput(q_d, dq_d, e_L, de_L, r_L, u_L, tuple(eta), tuple(u_eta), tuple(Pi),
                         tuple(u_m), rho_L, tuple(rho_eta), tuple(rho_pi), gamma_2, x_norm)
