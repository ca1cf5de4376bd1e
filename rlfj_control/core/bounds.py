"""Parameter bounds and the bounding functions rho_L, rho_eta_i, rho_pi_i (3.18), Section III-D.

The controller knows the nominal model and a relative bound ``u`` on the uncertain parameters
(link mass and length, J_i, B_i, K_i; the gear ratios and gravity are taken as known): every true
value lies in nominal * [1 - u, 1 + u] (the paper's Section V uses u = 0.5). From that box the
constants of (2.5), (2.7), (2.9)-(2.11) follow, and each rho is built as Section III-D outlines:
the triangle inequality over the terms of w_L (3.4), w_eta_i (3.10) and w_pi_i (3.14), each term
bounded by the box and the measured q, dq, q_mi, dq_mi; the link acceleration inside w_pi_i is
bounded through (3.42)-(3.43).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .model import RLFJModel
from .norms import Norm


@dataclass(frozen=True)
class ModelBounds:
    """Bounds on the RLFJ model over the uncertainty box."""

    m_U: float            # lambda_max{M(q)} over the box, (2.5) (constant for single links)
    m_L: float            # lambda_min{M(q)} over the box, (2.5)
    j_U: tuple            # per actuator i: upper bound of J_i per joint, (2.11)
    j_L: tuple            # per actuator i: lower bound of J_i per joint, (2.11)
    kbar_U: tuple         # per actuator i: upper bound of K_bar_i per joint, (2.7)
    kbar_L: tuple         # per actuator i: lower bound of K_bar_i per joint, (2.7)
    b_U: tuple            # per actuator i: upper bound of B_i per joint
    gamma: tuple          # per actuator i: gear ratio Gamma_i (known)
    g_U: np.ndarray       # m g L per joint at the box's upper corner: |G_j(q)| <= g_U_j |trig q_j|
    convention: str       # gravity convention of the single link ('sin' or 'cos')
    T_L_bound: float      # |T_L| per joint
    T_m_bound: float      # |T_mi| per joint

    @property
    def kbar_TL(self) -> float:
        """k_bar_TL = k_bar_L1 + k_bar_L2 (2.10), with k_bar_Li = lambda_min{K_bar_i} (2.7)."""
        return float(np.min(self.kbar_L[0]) + np.min(self.kbar_L[1]))

    @property
    def gamma_2(self) -> float:
        """gamma_2 = 1/2 max{m_U, 1, j_U1, j_U2} (3.16), the smallest value (3.20) allows.

        m_U does not depend on q for single links, so gamma_2 is a constant here and the
        circularity of gamma_2(||x||) with x (which contains u_L through eta_i) does not arise.
        """
        return 0.5 * max(self.m_U, 1.0, float(np.max(self.j_U[0])), float(np.max(self.j_U[1])))

    @property
    def lambda_1(self) -> float:
        """lambda_1 = 1/2 min{m_L, 1, j_L1, j_L2} (3.19)."""
        return 0.5 * min(self.m_L, 1.0, float(np.min(self.j_L[0])), float(np.min(self.j_L[1])))

    def gravity_bound(self, q: np.ndarray) -> np.ndarray:
        """Per-joint bound on |G(q)| over the box."""
        trig = np.sin(q) if self.convention == 'sin' else np.cos(q)
        return self.g_U * np.abs(trig)


def model_bounds(nominal: RLFJModel, uncertainty: float, T_L_bound: float,
                 T_m_bound: float) -> ModelBounds:
    """Bounds of the box nominal * [1 - u, 1 + u] on link mass and length, J_i, B_i, K_i."""
    lo, hi = 1.0 - uncertainty, 1.0 + uncertainty
    links = nominal.links
    inertia = links.mass * links.length ** 2          # single link: M = m L^2, monotone
    acts = (nominal.act1, nominal.act2)
    return ModelBounds(
        m_U=float(np.max(inertia)) * hi ** 3,
        m_L=float(np.min(inertia)) * lo ** 3,
        j_U=tuple(a.J * hi for a in acts),
        j_L=tuple(a.J * lo for a in acts),
        kbar_U=tuple(a.K_bar * hi for a in acts),
        kbar_L=tuple(a.K_bar * lo for a in acts),
        b_U=tuple(a.B * hi for a in acts),
        gamma=tuple(a.gamma for a in acts),
        g_U=links.mass * links.gravity * links.length * hi ** 2,
        convention=links.convention,
        T_L_bound=T_L_bound,
        T_m_bound=T_m_bound,
    )


def rho_L(b: ModelBounds, q: np.ndarray, link_acc_ref: np.ndarray, nrm: Norm) -> float:
    """rho_L >= ||w_L|| (3.18) for w_L = M (ddq_d + alpha de_L) + G + T_L (3.4), V_m = F = 0.

    ``link_acc_ref`` is ddq_d + alpha de_L.
    """
    n = q.size
    return (b.m_U * nrm(link_acc_ref) + nrm(b.gravity_bound(q))
            + b.T_L_bound * math.sqrt(n))


def rho_eta(b: ModelBounds, i: int, r_L: np.ndarray, nrm: Norm) -> float:
    """rho_eta_i >= ||K_bar_i r_L||, the bound of w_eta_i (3.10) with u_L_dot = 0.

    This is the paper's Section V shortcut (derivative_mode 'zero'): the term 1/2 u_L_dot of
    w_eta_i is dropped from the law and from its bound.
    """
    return nrm(b.kbar_U[i] * r_L)


def rho_pi(b: ModelBounds, i: int, q: np.ndarray, dq_m: np.ndarray, z: tuple,
           eta: np.ndarray, nrm: Norm) -> float:
    """rho_pi_i >= ||w_pi_i|| (3.18) for w_pi_i of (3.14) with u_eta_dot = 0.

    Terms: B_i dq_mi; Gamma_i K_i (Gamma_i q_mi - q) = Gamma_i K_bar_i z_i; T_mi; eta_i; and
    J_i Gamma_i^-1 ddq with ddq bounded through (3.42)-(3.43):
    ||ddq|| <= (||K_bar_1 z_1|| + ||K_bar_2 z_2|| + ||G|| + ||T_L||) / m_L.
    """
    n = q.size
    acc_bound = (nrm(b.kbar_U[0] * z[0]) + nrm(b.kbar_U[1] * z[1])
                 + nrm(b.gravity_bound(q)) + b.T_L_bound * math.sqrt(n)) / b.m_L   # (3.43)
    j_over_gamma = float(np.max(b.j_U[i] / b.gamma[i]))
    return (nrm(b.b_U[i] * dq_m) + nrm(b.gamma[i] * b.kbar_U[i] * z[i])
            + b.T_m_bound * math.sqrt(n) + nrm(eta) + j_over_gamma * acc_bound)
