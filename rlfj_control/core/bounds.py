"""Parameter bounds and the bounding functions rho_L, rho_eta_i, rho_pi_i (3.18), Section III-D.

The controller knows the nominal model and a relative bound u_k on each model parameter that
may be uncertain (:class:`Box`: link mass and length, J_i, B_i, K_i, each u or 0; the gear ratios
and gravity are taken as known): every true value lies in nominal * [1 - u_k, 1 + u_k] (the
paper's Section V uses u = 0.5 on "the model parameters"). From that box the
constants of (2.5), (2.7), (2.9)-(2.11) follow, and each rho is built as Section III-D outlines:
the triangle inequality over the terms of w_L (3.4), w_eta_i (3.10) and w_pi_i (3.14), each term
bounded by the box and the measured q, dq, q_mi, dq_mi; the link acceleration inside w_pi_i is
bounded through (3.42)-(3.43). The measured states may carry leading batch axes (..., n), with
norms over the last axis: each rho is then an array of the batch shape.
"""
from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .model import RLFJModel, trig
from .norms import Norm
from .params import UNCERTAIN


@dataclass(frozen=True)
class Box:
    """The uncertainty box: parameter k of :data:`~.params.UNCERTAIN` lies in
    nominal_k * [1 - u_k, 1 + u_k]; u_k = 0 for a parameter taken as known.

    Every bound of this module is monotone in each parameter, so it is attained at the box's
    lower or upper corner in that parameter.
    """

    u: tuple              # u_k per name of UNCERTAIN, in that order

    @classmethod
    def of(cls, uncertainty: float, uncertain=UNCERTAIN) -> 'Box':
        """``uncertainty`` on the parameters named in ``uncertain``, 0 on the others."""
        unknown = [name for name in uncertain if name not in UNCERTAIN]
        if unknown:
            raise ValueError(f'uncertainty box: unknown parameter(s) {", ".join(unknown)}; '
                             f'each must be one of {", ".join(UNCERTAIN)}')
        return cls(tuple(float(uncertainty) if name in uncertain else 0.0 for name in UNCERTAIN))

    @classmethod
    def from_params(cls, p) -> 'Box':
        """The box of a controller parameter set: ``uncertainty`` on ``uncertain_parameters``."""
        return cls.of(p['uncertainty'], p['uncertain_parameters'])

    def rel(self, name: str) -> float:
        """u_k of the parameter ``name`` (a name of UNCERTAIN)."""
        return self.u[UNCERTAIN.index(name)]

    @property
    def mass(self) -> float:
        return self.rel('link_mass_kg')

    @property
    def length(self) -> float:
        return self.rel('link_length_m')

    def J(self, i: int) -> float:
        """u of J of actuator i + 1 (i = 0, 1)."""
        return self.u[2 + i]

    def B(self, i: int) -> float:
        return self.u[4 + i]

    def K(self, i: int) -> float:
        return self.u[6 + i]

    def uncertain(self) -> tuple:
        """The names with u_k > 0."""
        return tuple(name for name, u in zip(UNCERTAIN, self.u) if u > 0.0)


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

    # Constants of the law and the bounding functions, evaluated once per bounds object (the
    # dataclass is frozen: cached_property stores into the instance dict, not via setattr).
    @cached_property
    def kbar_TL(self) -> float:
        """k_bar_TL = k_bar_L1 + k_bar_L2 (2.10), with k_bar_Li = lambda_min{K_bar_i} (2.7)."""
        return float(np.min(self.kbar_L[0]) + np.min(self.kbar_L[1]))

    @cached_property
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

    @cached_property
    def T_L_norm(self) -> float:
        """||T_L|| <= T_L_bound sqrt(n): the bound per joint over the n joints."""
        return self.T_L_bound * math.sqrt(np.size(self.g_U))

    @cached_property
    def T_m_norm(self) -> float:
        """||T_mi|| <= T_m_bound sqrt(n)."""
        return self.T_m_bound * math.sqrt(np.size(self.g_U))

    @cached_property
    def gk_U(self) -> tuple:
        """Per actuator i: Gamma_i k_bar_Ui, the factor of z_i in w_pi_i (3.14)."""
        return tuple(g * k for g, k in zip(self.gamma, self.kbar_U))

    @cached_property
    def j_over_gamma(self) -> tuple:
        """Per actuator i: max_j J_Ui / Gamma_i, the factor of ||ddq|| in rho_pi_i."""
        return tuple(float(np.max(j / g)) for j, g in zip(self.j_U, self.gamma))

    def as_floats(self) -> 'ModelBounds':
        """These bounds of one joint with every per-joint array (1,) a Python float.

        The law then runs the same expressions on floats for one joint and one sample (no numpy
        call per operation); floats broadcast like the arrays (1,) they replace. Only for n = 1.
        """
        if np.size(self.g_U) != 1:
            raise ValueError(f'ModelBounds.as_floats: one joint only, not {np.size(self.g_U)}')

        def one(v):
            if isinstance(v, tuple):
                return tuple(one(x) for x in v)
            return float(np.asarray(v).reshape(())) if isinstance(v, np.ndarray) else v
        return dataclasses.replace(self, **{f.name: one(getattr(self, f.name))
                                            for f in dataclasses.fields(self)})

    def gravity_bound(self, q):
        """Per-joint bound on |G(q)| over the box; q (..., n), or one joint's float."""
        if self.convention == 'const':
            return self.g_U
        return self.g_U * abs(trig(self.convention, q))     # a float: with math (model.trig)


def model_bounds(nominal: RLFJModel, box: Box, T_L_bound: float,
                 T_m_bound: float) -> ModelBounds:
    """Bounds over the box (link mass and length, J_i, B_i, K_i, each nominal *
    [1 - u_k, 1 + u_k])."""
    links = nominal.links
    acts = (nominal.act1, nominal.act2)
    m_L, m_U = inertia_extremes(links, box)
    if type(links).__name__ == 'SingleLink':
        # |G| = m g L |trig q|, increasing in m and L: the upper corner
        g_U = links.mass * links.gravity * links.length * ((1 + box.mass) * (1 + box.length))
        convention = links.convention
    else:
        # other arms (TwoLink): |G_j(q)| bounded by the sum of the upper-corner coefficients,
        # with |trig| <= 1 ('const')
        g_U = np.abs(links.with_params(links.mass * (1 + box.mass),
                                       links.length * (1 + box.length)).gravity_b(
            np.zeros((1, links.n)) + (math.pi / 2 if links.convention == 'sin' else 0.0)))[0]
        g_U = np.full(links.n, float(np.sum(g_U)))
        convention = 'const'
    return ModelBounds(
        m_U=m_U,
        m_L=m_L,
        j_U=tuple(a.J * (1 + box.J(i)) for i, a in enumerate(acts)),
        j_L=tuple(a.J * (1 - box.J(i)) for i, a in enumerate(acts)),
        kbar_U=tuple(a.K_bar * (1 + box.K(i)) for i, a in enumerate(acts)),
        kbar_L=tuple(a.K_bar * (1 - box.K(i)) for i, a in enumerate(acts)),
        b_U=tuple(a.B * (1 + box.B(i)) for i, a in enumerate(acts)),
        gamma=tuple(a.gamma for a in acts),
        g_U=g_U,
        convention=convention,
        T_L_bound=T_L_bound,
        T_m_bound=T_m_bound,
    )


def rho_L(b: ModelBounds, g_bound, link_acc_ref, nrm: Norm) -> float:
    """rho_L >= ||w_L|| (3.18) for w_L = M (ddq_d + alpha de_L) + G + T_L (3.4), V_m = F = 0.

    ``link_acc_ref`` is ddq_d + alpha de_L, ``g_bound`` is ``b.gravity_bound(q)``.
    """
    return b.m_U * nrm(link_acc_ref) + nrm(g_bound) + b.T_L_norm


def rho_eta(b: ModelBounds, i: int, r_L, nrm: Norm) -> float:
    """rho_eta_i >= ||K_bar_i r_L||, the bound of w_eta_i (3.10) with u_L_dot = 0.

    This is the paper's Section V shortcut (derivative_mode 'zero'): the term 1/2 u_L_dot of
    w_eta_i is dropped from the law and from its bound.
    """
    return nrm(b.kbar_U[i] * r_L)


def rho_pi(b: ModelBounds, i: int, g_bound, dq_m, z: tuple, eta, nrm: Norm) -> float:
    """rho_pi_i >= ||w_pi_i|| (3.18) for w_pi_i of (3.14) with u_eta_dot = 0.

    Terms: B_i dq_mi; Gamma_i K_i (Gamma_i q_mi - q) = Gamma_i K_bar_i z_i; T_mi; eta_i; and
    J_i Gamma_i^-1 ddq with ddq bounded through (3.42)-(3.43):
    ||ddq|| <= (||K_bar_1 z_1|| + ||K_bar_2 z_2|| + ||G|| + ||T_L||) / m_L.
    ``g_bound`` is ``b.gravity_bound(q)``.
    """
    acc_bound = (nrm(b.kbar_U[0] * z[0]) + nrm(b.kbar_U[1] * z[1])
                 + nrm(g_bound) + b.T_L_norm) / b.m_L                       # (3.43)
    return (nrm(b.b_U[i] * dq_m) + nrm(b.gk_U[i] * z[i])
            + b.T_m_norm + nrm(eta) + b.j_over_gamma[i] * acc_bound)


# --- Residual bounds for derivative_mode 'model' (nominal feedforward at every level) -------

@dataclass(frozen=True)
class ResidualBounds:
    """What the 'model' mode needs to bound the residual w - w_hat of (3.4), (3.10), (3.14).

    The link dynamics are linear in base parameters theta (M a + V_m v + G = Y theta); each
    theta_k is a product of box parameters with positive powers, so it is monotone and its
    range over the box is [theta_k(lower corner), theta_k(upper corner)]. With
    delta_k = max |theta_k - theta_hat_k| the residual of any term of that form obeys
    ||Y (theta - theta_hat)|| <= || |Y| delta || (triangle inequality entry by entry), which is
    what :func:`link_residual` evaluates (with the smooth |.| of (3.45), so the bound is smooth
    and still an upper bound).
    """

    delta_theta: np.ndarray     # (p,)
    rel_K: float                # |K_bar_i - K_bar_hat_i| <= rel_K K_bar_hat_i, same for K_bar_T
    dKbar: tuple                # per actuator: u_Ki * K_bar_hat_i, per joint
    dJ: tuple                   # per actuator: |J_i - J_hat_i| bound, per joint
    dB: tuple                   # per actuator: |B_i - B_hat_i| bound, per joint
    J_U: tuple                  # per actuator: upper bound of J_i, per joint
    m_L: float                  # lambda_min{M(q)} over box and q, (2.5)
    T_L_bound: float
    T_m_bound: float


def theta_range(links, box: Box):
    """(lower, upper) base parameters over the box of mass and length (each theta_k is a
    product of them with positive powers: the lower and upper corners)."""
    lo = links.with_params(links.mass * (1 - box.mass), links.length * (1 - box.length))
    hi = links.with_params(links.mass * (1 + box.mass), links.length * (1 + box.length))
    return lo.theta(), hi.theta()


def inertia_extremes(links, box: Box, samples: int = 73) -> tuple[float, float]:
    """(min lambda_min, max lambda_max) of M(q) over the box (2.5).

    Single links (any n): M = diag(m_j L_j^2) does not depend on q, its eigenvalues are the
    m_j L_j^2, each increasing in m_j and L_j; so over the box the extremes are exact in closed
    form, min_j m_j L_j^2 (1 - u_m)(1 - u_L)^2 and max_j m_j L_j^2 (1 + u_m)(1 + u_L)^2 (the
    corners all low / all high). These are the values the grid below attains at those corners
    (it contains them), to rounding, without its 3^(2 n) parameter points (4.8e6 for n = 7).

    Other arms: evaluated over the physical parameter box (every mass at 1 - u_m, 1, 1 + u_m
    and every length at 1 - u_L, 1, 1 + u_L: the corners and mid-points) and the relative angle
    q_2 on a grid of ``samples`` points. (Over the theta box, treating the base parameters as
    independent, lambda_min would be attained at corners but is negative for the 2-link arm at
    +/-50 %: the theta box holds non-physical combinations.)
    """
    u_m, u_l = box.mass, box.length
    if type(links).__name__ == 'SingleLink':
        inertia = links.mass * links.length ** 2
        return (float(np.min(inertia)) * ((1.0 - u_m) * (1.0 - u_l) ** 2),
                float(np.max(inertia)) * ((1.0 + u_m) * (1.0 + u_l) ** 2))
    n = links.n
    q = np.zeros((samples, n))
    if n > 1:
        q[:, 1] = np.linspace(-math.pi, math.pi, samples)
    levels_m = sorted({1.0 - u_m, 1.0, 1.0 + u_m})
    levels_l = sorted({1.0 - u_l, 1.0, 1.0 + u_l})
    lam_min, lam_max = math.inf, 0.0
    for f in itertools.product(*([levels_m] * n + [levels_l] * n)):
        arm = links.with_params(links.mass * np.array(f[:n]), links.length * np.array(f[n:]))
        ev = np.linalg.eigvalsh(arm.inertia_b(q))
        lam_min, lam_max = min(lam_min, float(ev.min())), max(lam_max, float(ev.max()))
    return lam_min, lam_max


def _inertia_from_theta(links, theta: np.ndarray, q: np.ndarray) -> np.ndarray:
    """M(q) for base parameters theta (M is linear in theta: sum of theta_k dM/dtheta_k)."""
    P, n = q.shape
    zero = np.zeros((P, n))
    M = np.zeros((P, n, n))
    for k in range(theta.size):
        e = np.zeros(theta.size)
        e[k] = 1.0
        for j in range(n):
            a = zero.copy()
            a[:, j] = 1.0
            col = np.einsum('pik,k->pi', links.regressor_b(q, zero, zero, a), e)
            col_g = np.einsum('pik,k->pi', links.regressor_b(q, zero, zero, zero), e)
            M[:, :, j] += theta[k] * (col - col_g)
    return M


def residual_bounds(nominal: RLFJModel, box: Box, T_L_bound: float,
                    T_m_bound: float, centre: RLFJModel | None = None) -> ResidualBounds:
    """Residual bounds over the box (link mass and length, J_i, B_i, K_i; gear ratios and
    gravity known) of the model ``nominal``, the box around ``centre`` (default ``nominal``;
    another where the law's model is not the box's centre, parameter model_mass_position:
    only its links may differ). |K_bar_T - K_bar_hat_T| <= max_i u_Ki K_bar_hat_T gives
    rel_K."""
    box_links = (centre or nominal).links
    lo, hi = theta_range(box_links, box)
    th = nominal.links.theta()
    acts = (nominal.act1, nominal.act2)
    m_L, _ = inertia_extremes(box_links, box)
    return ResidualBounds(
        delta_theta=np.maximum(hi - th, th - lo),
        rel_K=max(box.K(0), box.K(1)),
        dKbar=tuple(box.K(i) * a.K_bar for i, a in enumerate(acts)),
        dJ=tuple(box.J(i) * a.J for i, a in enumerate(acts)),
        dB=tuple(box.B(i) * a.B for i, a in enumerate(acts)),
        J_U=tuple((1 + box.J(i)) * a.J for i, a in enumerate(acts)),
        m_L=m_L,
        T_L_bound=T_L_bound,
        T_m_bound=T_m_bound,
    )


def link_residual(links, rb: ResidualBounds, q, dq, v, a, sigma: float,
                  sigma_Y: float | None = None) -> np.ndarray:
    """Smooth upper bound of ||(M - M_hat) a + (V_m - V_m_hat) v + G - G_hat|| at P points.

    ``|| sqrt(Y^2 + sigma_Y) delta ||`` with the smooth |.| (sigma_Y, default sigma; parameter
    regressor_sigma) and the smooth norm ||.||_s (3.45) of sigma. The smooth |.| exceeds |Y| by
    at most sqrt(sigma_Y) per entry, and its curvature where an entry crosses 0 is
    1/sqrt(sigma_Y): the law differentiates rho_L twice along the trajectory (u_L_ddot inside
    u_m (3.14)), so a small sigma_Y there turns the crossing of a = ddq_d + alpha de_L into a
    torque spike (docs/design.md section 4).
    Points (..., n). The product with delta is summed term by term, in order (add.accumulate:
    result_k = result_k-1 + term_k), so each point's value does not depend on the batch around
    it (a stacked ``@`` loops per point and is slow; one BLAS product over all points may round
    a row differently by its position). The order matters: the law differentiates this bound
    numerically, which magnifies a change of 1e-16 in it to 1e-10 in rho_pi (a pairwise sum over
    the row did that).
    """
    Y = links.regressor_b(q, dq, v, a)
    terms = np.sqrt(Y * Y + (sigma if sigma_Y is None else sigma_Y)) * rb.delta_theta
    per_joint = np.add.accumulate(terms, axis=-1)[..., -1]
    return np.sqrt(np.add.reduce(per_joint * per_joint, -1) + sigma)   # ndarray.sum, unwrapped
