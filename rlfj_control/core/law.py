"""The robust control law (3.1)-(3.17) for two actuators per joint. ROS-free.

One call of :meth:`RobustLaw.step` maps one measured sample (t, q, dq, q_m1, dq_m1, q_m2, dq_m2)
to the two torque commands u_m1, u_m2 and every internal quantity the paper names. The ROS
controller node, the offline simulator, the batch simulator and the tests all call this same
method.

Batches: the measured states may carry leading batch axes (..., n), and the gains and epsilons
(:class:`Gains`) may be arrays of a batch shape G (scalars) or G + (2,) (per actuator) that
broadcasts against them; every output then carries the batch axes (the scalars rho_L, gamma_2,
||x|| become arrays of the batch shape). One sample with the gains of a params file is the
batch of none: :mod:`rlfj_sim.batch` sweeps candidates x plants through the same arithmetic.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from . import bounds as bnd
from .actuator_check import ActuatorCheck
from .anti_windup import ModelRecoveryAntiWindup, command_pair, recovery_model
from .length_id import LengthPlans, fall_length, kept_length
from .model import model_from_params, trig
from . import law_kernel as kernel
from .motor_fit import NOT_TAKEN, MotorFit
from .shares import SPLITS, ShareSchedule, balanced_shares
from .startup import snap_plan
from .trajectory import Sinusoid


@dataclass(frozen=True)
class Gains:
    """Gains and epsilons of (3.2), (3.15), (3.17); index 0/1 is actuator 1/2 (last axis).

    Floats and pairs for one controller; for a batch, arrays of a batch shape G (alpha, k_L,
    eps_L) and G + (2,) (k_eta, k_pi, eps_eta, eps_pi).
    """

    alpha: float
    k_L: float
    k_eta: tuple
    k_pi: tuple
    eps_L: float
    eps_eta: tuple
    eps_pi: tuple

    NAMES = ('alpha_per_s', 'k_L', 'k_eta', 'k_pi', 'eps_L', 'eps_eta', 'eps_pi')

    def values(self) -> tuple:
        """The fields in the order of :attr:`NAMES` (the parameter names)."""
        return (self.alpha, self.k_L, self.k_eta, self.k_pi, self.eps_L, self.eps_eta,
                self.eps_pi)


def gains_from_params(p: Mapping) -> Gains:
    """The gains and epsilons of a validated controller parameter set."""
    return Gains(alpha=p['alpha_per_s'], k_L=p['k_L'], k_eta=tuple(p['k_eta']),
                 k_pi=tuple(p['k_pi']), eps_L=p['eps_L'], eps_eta=tuple(p['eps_eta']),
                 eps_pi=tuple(p['eps_pi']))


def _scalar(x):
    """A gain or epsilon as a float when it is one number (faster arithmetic), else an array."""
    return float(x) if np.ndim(x) == 0 else np.asarray(x, float)


def _norms(smooth: bool, sigma: float):
    """(||.||_s, ||.||_m) of one joint's float (RobustLaw's float path): the smooth norms
    (3.45), or |.| as (y^2) ** 0.5 twice (the rounding of the n-vector norm for n = 1)."""
    if not smooth:
        def euclid(y):
            return (y * y) ** 0.5
        return euclid, euclid
    root = math.sqrt(sigma)

    def norm_s(y):
        return (y * y + sigma) ** 0.5                     # ||y||_s >= ||y|| (3.46)

    def norm_m(y):
        return (y * y + sigma) ** 0.5 - root              # ||y||_m <= ||y|| (3.46)
    return norm_s, norm_m


def trajectory_from_params(p: Mapping) -> Sinusoid:
    """The desired trajectory (5.2) of a validated controller parameter set."""
    def arr(name):
        return np.asarray(p[name], dtype=float)
    return Sinusoid(arr('qd_amplitude_rad'), arr('qd_frequency_rad_s'), arr('qd_offset_rad'))


def law_model_from_params(p: Mapping):
    """The law's model of a validated controller parameter set: the model parameters, with the
    link mass moved to ``model_mass_position`` in the box (link_mass_kg * (1 + position * u)).
    The box itself stays around link_mass_kg (:func:`bounds_from_params`)."""
    u = bnd.Box.from_params(p).mass * p['model_mass_position']
    return model_from_params(dict(p, link_mass_kg=[m * (1.0 + u) for m in p['link_mass_kg']]))


def bounds_from_params(p: Mapping) -> bnd.ModelBounds:
    """Bounds (2.5)-(2.11) over the uncertainty box of the parameters: around their model
    values, whatever ``model_mass_position`` the law's model takes."""
    return bnd.model_bounds(model_from_params(p), bnd.Box.from_params(p), p['T_L_bound_Nm'],
                            p['T_m_bound_Nm'])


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


class _CommandLimit:
    """What every law shares at its output: the actuators' rating.

    ``command_limit`` (2,) [N m] (params 'command_limit_Nm', set by :func:`make_law`): |u_mi|
    is clipped to it where it is > 0. The plant applies at most its own limit anyway, so what
    the actuators do is unchanged; the commands stay what an actuator can do, also for an
    actuator that failed unnoticed (its loop otherwise winds its command up to ~1e4 N m).
    """

    command_limit = None

    def _limited(self, out: LawOutput) -> LawOutput:
        lim = self.command_limit
        if lim is None:
            return out
        out.u_m = tuple(np.minimum(np.maximum(u, -L), L) if L > 0.0 else u   # np.clip, faster
                        for u, L in zip(out.u_m, lim))
        return out

    def sent(self, u_m) -> None:
        """The command pair actually sent after the last step, when the caller changed the
        law's output (a bumpless fade, a zero command in place of a non-finite one): a law that
        tests its actuators (the anti-windup's check) tests the next period against it."""
        check = getattr(self, 'actuator_check', None)
        if check is not None:
            check.resend(command_pair(u_m))
        fit = getattr(self, 'motor_fit', None)
        if fit is not None:
            fit.resend(command_pair(u_m))

    def actuator_failures(self) -> list[tuple[int, int, float]]:
        """(actuator 1 or 2, joint index, t [s]) of each actuator the anti-windup's check
        (core/actuator_check.py) found not delivering its command; [] for a law without it."""
        check = getattr(self, 'actuator_check', None)
        return [] if check is None else check.found()


# --- what the compiled laws (law_kernel) share: their arguments and outputs ---------------------
def _gain_matrix(g: Gains, gamma_2: float) -> np.ndarray:
    """The gains as (3.15) multiplies them, per run, G + (11,), the compiled laws' layout
    (law_kernel): alpha, k_L gamma_2, eps_L, k_eta_i gamma_2, k_pi_i gamma_2, eps_eta_i,
    eps_pi_i."""
    k_eta, k_pi = np.asarray(g.k_eta, float), np.asarray(g.k_pi, float)
    eps_eta, eps_pi = np.asarray(g.eps_eta, float), np.asarray(g.eps_pi, float)
    cols = [np.asarray(c, float) for c in (
        g.alpha, _scalar(g.k_L) * gamma_2, g.eps_L, k_eta[..., 0] * gamma_2,
        k_eta[..., 1] * gamma_2, k_pi[..., 0] * gamma_2, k_pi[..., 1] * gamma_2,
        eps_eta[..., 0], eps_eta[..., 1], eps_pi[..., 0], eps_pi[..., 1])]
    shape = np.broadcast_shapes(*(c.shape for c in cols))
    return np.stack([np.broadcast_to(c, shape) for c in cols], axis=-1)


def _trajectory_arg(tr: Sinusoid, n: int) -> np.ndarray:
    """q_d (5.2) as the kernels take it, (5, n): a, w, c, a w, -a w^2."""
    aw, aw2, _ = tr._factors
    return np.stack([np.broadcast_to(np.asarray(v, float), (n,))
                     for v in (tr.amplitude, tr.omega, tr.offset, aw, aw2)])


def _states(q, dq, q_m1, dq_m1, q_m2, dq_m2) -> np.ndarray:
    """One sample's six states as one array (6, ..., n), the compiled laws' input."""
    try:
        return np.array((q, dq, q_m1, dq_m1, q_m2, dq_m2), float)
    except ValueError:      # states of different (broadcastable) shapes
        return np.stack(np.broadcast_arrays(*(np.asarray(x, float) for x in
                                              (q, dq, q_m1, dq_m1, q_m2, dq_m2))))


def _batch(X: np.ndarray, gains: np.ndarray) -> tuple:
    """(batch shape, X as (6, B, n) C-contiguous) for states X (6, ..., n) and the gain matrix
    G + (11,): the batch is the states' and the gains' broadcast."""
    n = X.shape[-1]
    if X.ndim == 2 and gains.ndim == 1:          # one run: a view, no broadcast
        return (), X.reshape((6, 1, n))
    shape = X.shape[1:-1]
    if gains.ndim > 1:
        shape = np.broadcast_shapes(shape, gains.shape[:-1])
    return shape, np.ascontiguousarray(np.broadcast_to(X, (6,) + shape + (n,)).reshape(
        (6, -1, n)))


def _law_output(out: np.ndarray, rho: np.ndarray, shape: tuple, X: np.ndarray,
                gamma_2: float) -> LawOutput:
    """The LawOutput of a compiled sample: out (B, N_OUT, n) and rho (B, 6) of the batch
    ``shape`` (law_kernel.step's layout), for the states X (6, ..., n). One run: views of one
    array and floats; a batch: arrays of the batch shape, q_d and dq_d (n,) as the trajectory
    gives them."""
    if shape == ():
        (u_1, u_2, eta_1, eta_2, ue_1, ue_2, Pi_1, Pi_2, r_L, u_L, q_d, dq_d, e_L,
         de_L) = out[0]
        rho = rho[0].tolist()
    else:
        n = out.shape[-1]
        (u_1, u_2, eta_1, eta_2, ue_1, ue_2, Pi_1, Pi_2, r_L, u_L, q_d, dq_d, _, _) = (
            np.moveaxis(out.reshape(shape + out.shape[1:]), -2, 0))
        q_d, dq_d = q_d.reshape((-1, n))[0].copy(), dq_d.reshape((-1, n))[0].copy()
        e_L, de_L = q_d - X[0], dq_d - X[1]
        rho = [rho[:, k].reshape(shape) for k in range(6)]
    return LawOutput(q_d, dq_d, e_L, de_L, r_L, u_L, (eta_1, eta_2), (ue_1, ue_2),
                     (Pi_1, Pi_2), (u_1, u_2), rho[0], (rho[1], rho[2]), (rho[3], rho[4]),
                     gamma_2, rho[5])


class _GainRows:
    """The gain matrix of a compiled law broadcast to a batch shape, (B, 11), made once per
    shape (``_gain_arg`` dict, ``_gain_mat`` G + (11,))."""

    def _gain_rows(self, shape: tuple) -> np.ndarray:
        g = self._gain_arg.get(shape)
        if g is None:
            g = self._gain_arg[shape] = _rows(self._gain_mat, shape, (11,))
        return g


def _rows(x, shape: tuple, tail: tuple) -> np.ndarray:
    """x (..., *tail) broadcast to the batch ``shape``, as the kernel's C-contiguous, writeable
    (B, *tail) (numba compiles read-only or strided arrays as other signatures)."""
    x = np.asarray(x, float)
    if x.shape == shape + tail and x.flags.c_contiguous and x.flags.writeable:
        return x.reshape((-1,) + tail)                  # a view
    return np.broadcast_to(x, shape + tail).reshape((-1,) + tail).copy()


def _robust_term(y: np.ndarray, rho_s: float, rho_m: float, ny_m: float, eps: float) -> np.ndarray:
    """y rho_s^2 / (rho_m ||y||_m + eps): the form of v_L, v_eta_i, v_pi_i (3.17), (3.44).

    With Euclidean norms rho_s = rho_m = rho and ||y||_m = ||y||, which is (3.17) itself.
    y a float or a vector (n,); rho_s, rho_m, ny_m, eps floats (RobustLaw's float path; the
    kernels compute the same, law_kernel._paper_gain, _robust_gain).
    """
    return y * (rho_s * rho_s / (rho_m * ny_m + eps))


class RobustLaw(_CommandLimit, _GainRows):
    """u_m1, u_m2 from (3.15)-(3.17), with bounding functions from :mod:`.bounds`.

    ``derivative_mode='zero'`` is the paper's Section V simulation: u_L_dot = u_eta_dot = 0 in
    (3.10) and (3.14). With ``smooth_norms`` the robust terms use (3.44)-(3.45).

    Speed: every constant (bounds, gains times gamma_2) is evaluated once here. A sample of one
    joint with one run's gains runs on Python floats (bounds
    :meth:`~.bounds.ModelBounds.as_floats`, trajectory :meth:`~.trajectory.Sinusoid.as_floats`,
    :mod:`math` for sin and cos, :func:`.bounds.rho_L`, :func:`.bounds.rho_eta`,
    :func:`.bounds.rho_pi`) and returns arrays (1,) as for any n; every other sample (n > 1,
    batches of states or gains) runs compiled (:func:`.law_kernel.paper_step`, the same
    expressions in the same order). The two agree to rounding: the floats' ``** 0.5`` is the
    C library's pow, the kernel's (and numpy's for arrays) is sqrt, which differ in the last
    bit for about 1 in 1200 arguments.
    """

    def __init__(self, nominal, bounds: bnd.ModelBounds, gains: Gains, trajectory: Sinusoid,
                 smooth_norms: bool = False, sigma: float = 1e-6):
        self.nominal = nominal
        self.bounds = bounds
        self.gains = gains
        self.trajectory = trajectory
        self.smooth_norms = smooth_norms
        self._gamma_2 = bounds.gamma_2                                    # (3.16)
        self._kbar_TL = bounds.kbar_TL                                    # (2.10)
        self._gain_mat = _gain_matrix(gains, self._gamma_2)     # k gamma_2 of (3.15), per run
        self._gain_arg = {}
        n = nominal.n
        # one joint, one run's gains: the float path's constants (the gain row as floats)
        self._floats = n == 1 and self._gain_mat.ndim == 1
        if self._floats:
            self._norm_s, self._norm_m = _norms(smooth_norms, sigma)
            (self._alpha, self._kg_L, self._eps_L, *kg, eps_eta_1, eps_eta_2, eps_pi_1,
             eps_pi_2) = self._gain_mat.tolist()
            self._kg_eta, self._kg_pi = kg[0:2], kg[2:4]
            self._eps_eta, self._eps_pi = (eps_eta_1, eps_eta_2), (eps_pi_1, eps_pi_2)
            self._b = bounds.as_floats()
            self._trajectory_floats = trajectory.as_floats()
            self._inv_gamma = tuple(1.0 / g for g in self._b.gamma)
        # the kernel's constants (law_kernel.paper_step)
        b = bounds
        self._conv = {'sin': kernel.SIN, 'cos': kernel.COS, 'const': kernel.CONST_G}[
            b.convention]
        self._c = np.array([sigma, math.sqrt(sigma), b.m_U, b.m_L, b.T_L_norm, b.T_m_norm,
                            b.kbar_TL, *b.j_over_gamma])
        self._act = np.array([[np.broadcast_to(np.asarray(x, float), (n,)) for x in pair]
                              for pair in ((1.0 / b.gamma[0], 1.0 / b.gamma[1]), b.kbar_U,
                                           b.b_U, b.gk_U)])
        self._g_U = np.array(np.broadcast_to(np.asarray(b.g_U, float), (n,)))
        self._traj = _trajectory_arg(trajectory, n)
        kernel.warm_up()

    @classmethod
    def from_params(cls, p: Mapping, gains: Gains | None = None) -> 'RobustLaw':
        """Build from a validated controller parameter set (params.CONTROLLER_PARAMS);
        ``gains`` (e.g. a batch) replaces the gains and epsilons of ``p``."""
        gains = gains or gains_from_params(p)
        traj = trajectory_from_params(p)
        return cls(law_model_from_params(p), bounds_from_params(p), gains, traj,
                   p['smooth_norms'], p['sigma'])

    def _term(self, y, eps, rho_fn, *args) -> tuple:
        """Robust term of (3.17) / (3.44) for y, where rho_fn(*args, norm) is the bound."""
        if self.smooth_norms:
            rho_s, rho_m = rho_fn(*args, self._norm_s), rho_fn(*args, self._norm_m)
            return _robust_term(y, rho_s, rho_m, self._norm_m(y), eps), rho_s
        rho = rho_fn(*args, self._norm_s)
        return _robust_term(y, rho, rho, self._norm_s(y), eps), rho

    def step(self, t: float, q, dq, q_m1, dq_m1, q_m2, dq_m2) -> LawOutput:
        """One sample of the law at time t [s] from measured link and rotor states (..., n)."""
        if self._floats and np.shape(q) == (1,):          # one joint, one sample: floats
            return self._step_floats(float(t), float(q[0]), float(dq[0]), float(q_m1[0]),
                                     float(dq_m1[0]), float(q_m2[0]), float(dq_m2[0]))
        X = _states(q, dq, q_m1, dq_m1, q_m2, dq_m2)
        shape, X3 = _batch(X, self._gain_mat)
        out = np.empty((X3.shape[1], kernel.N_OUT, X3.shape[2]))
        rho = np.empty((X3.shape[1], 6))
        kernel.paper_step(float(t), X3, self._conv, bool(self.smooth_norms), self._c,
                          self._traj, self._act, self._g_U, self._gain_rows(shape), out, rho)
        return self._limited(_law_output(out, rho, shape, X, self._gamma_2))

    def _step_floats(self, t, q, dq, q_m1, dq_m1, q_m2, dq_m2) -> LawOutput:
        """:meth:`step` of one joint on Python floats (the command clip of _CommandLimit on
        floats: min / max keep a nan as np.minimum / np.maximum do)."""
        b = self._b
        q_d, dq_d, ddq_d, _ = self._trajectory_floats(t)
        e_L = q_d - q                                                     # (3.1)
        de_L = dq_d - dq
        r_L = self._alpha * e_L + de_L                                    # (3.2)
        z = (q_m1 - q * self._inv_gamma[0], q_m2 - q * self._inv_gamma[1])          # (3.5)
        dz = (dq_m1 - dq * self._inv_gamma[0], dq_m2 - dq * self._inv_gamma[1])
        dq_m = (dq_m1, dq_m2)
        g_bound = b.gravity_bound(q)

        acc_ref = ddq_d + self._alpha * de_L
        v_L, rho_L = self._term(r_L, self._eps_L, bnd.rho_L, b, g_bound, acc_ref)
        u_L = (self._kg_L * r_L + 2.0 * v_L) / self._kbar_TL             # (3.15), (3.17)
        half_u_L = 0.5 * u_L

        eta, u_eta, Pi, u_m, rho_eta, rho_pi = [], [], [], [], [], []
        for i in (0, 1):
            eta_i = half_u_L - z[i]                                       # (3.7)
            v_eta, rho_e = self._term(eta_i, self._eps_eta[i], bnd.rho_eta, b, i, r_L)
            u_eta_i = self._kg_eta[i] * eta_i + v_eta                     # (3.15)
            Pi_i = u_eta_i - dz[i]                                        # (3.11)
            v_pi, rho_p = self._term(Pi_i, self._eps_pi[i], bnd.rho_pi, b, i, g_bound,
                                     dq_m[i], z, eta_i)
            u_m_i = self._kg_pi[i] * Pi_i + v_pi                          # (3.15)
            eta.append(eta_i), u_eta.append(u_eta_i), Pi.append(Pi_i), u_m.append(u_m_i)
            rho_eta.append(rho_e), rho_pi.append(rho_p)

        if self.command_limit is not None:
            u_m = [min(max(u, -L), L) if L > 0.0 else u
                   for u, L in zip(u_m, self.command_limit.tolist())]
        x_norm = (r_L * r_L + (eta[0] * eta[0] + eta[1] * eta[1])
                  + (Pi[0] * Pi[0] + Pi[1] * Pi[1])) ** 0.5
        vectors = tuple(np.array((q_d, dq_d, e_L, de_L, r_L, u_L, *eta, *u_eta, *Pi,
                                  *u_m)).reshape(14, 1))            # arrays (1,), as for any n
        return LawOutput(*vectors[:6], vectors[6:8], vectors[8:10], vectors[10:12],
                         vectors[12:14], rho_L, tuple(rho_eta), tuple(rho_pi), self._gamma_2,
                         x_norm)

# =============================================================================================
# derivative_mode 'model': the design as the analysis intends
# =============================================================================================


def _pair(x_1, x_2) -> np.ndarray:
    """(x_1, x_2) of shape (..., n) as one array (..., 2, n): np.stack(axis=-2), faster."""
    x_1 = np.asarray(x_1, float)
    out = np.empty(x_1.shape[:-1] + (2,) + x_1.shape[-1:])
    out[..., 0, :] = x_1
    out[..., 1, :] = x_2
    return out


_soft_limit = kernel.soft_limit      # floats or arrays, compiled (law_kernel)
_cutoff = kernel.cutoff


class ModelDerivativeLaw(_CommandLimit, _GainRows):
    """The paper's cascade (3.1)-(3.17) with u_L_dot and u_eta_dot computed, not dropped.

    Why this and not the 'zero' shortcut: without 1/2 u_L_dot in w_eta_i (3.10), the eta_i
    loop (rate k_eta gamma_2 = 8.4 /s at the paper's gains) must follow a u_L whose slope in
    r_L is (k_L gamma_2 + 2 rho_L^2 / eps_L) / k_bar_TL ~ 1e4 rad per rad/s: the windups lag
    the embedded link torque by orders of magnitude in time scale and the loop diverges in
    continuous time; the same holds for u_eta_dot at the Pi_i level. The analysis (3.27)-(3.29)
    needs rho_eta_i >= ||w_eta_i|| including 1/2 u_L_dot, which then dominates rho_eta_i.
    Computing the derivatives removes that term from what the robust terms must dominate.

    How, with measured states only (Remark 3.1, Section III-D):

    * ``u_L(t, q, dq)`` and ``u_eta_i(t, q, dq, q_m1, q_m2)`` are functions of measured
      quantities; their time derivatives are directional derivatives along the state velocity
      (1, dq, ddq_hat, dq_m1, dq_m2), where the only unmeasured component, the link
      acceleration, comes from the nominal model (3.42): ddq_hat = M_hat^-1 (K_bar_hat_1 z_1 +
      K_bar_hat_2 z_2 - V_m_hat dq - G_hat). They are taken by central differences of the
      law's own functions (so any change of the law stays consistent with its derivative),
      all points of one sample evaluated in one batched call.
    * Nominal feedforward at each level: u_L = 2 K_bar_hat_T^-1 w_hat_L + k_bar_TL^-1 (k_L
      gamma_2 r_L + v_L); u_eta_i = 1/2 u_L_dot_hat + K_bar_hat_i r_L + k_eta gamma_2 eta_i +
      v_eta_i; u_mi = w_hat_pi_i + k_pi gamma_2 Pi_i + v_pi_i, with w_hat_* the nominal-model
      values of (3.4), (3.14). The Lyapunov argument (3.23)-(3.34) is unchanged with w_* replaced
      by the residuals w_* - w_hat_*, and the rho's bound only those residuals: model error of
      the link dynamics (|Y| delta_theta, see bounds.link_residual), of K_bar, J, B, the
      disturbances, and the derivative error dU/d(dq) (ddq - ddq_hat) with ||ddq - ddq_hat||
      bounded through (3.42)-(3.43) and m_L.
    * Smooth norms (3.44)-(3.45) throughout, so the derivatives exist (Remark 3.5).
    * Start-up: the plant starts at zero windup under full gravity while the paper starts with
      eta_i = Pi_i = 0 (Section V). At the first sample t0 the link therefore accelerates
      away from q_d at a0 = ddq_d(t0) - ddq_hat(t0) (9.8 rad/s^2 in the paper's setting), and
      any fast loop would answer that with torques far beyond the limit. The law tracks
      q_d' = q_d - e_s(t) with e_s(t) = p(tau) psi(tau / T), tau = t - t0, T = ``startup_s``,
      psi the cutoff of :func:`_cutoff` and p a cubic chosen so that e_s matches the measured
      error, error rate, and the model error acceleration and jerk at t0, so e_L, r_L,
      eta_i and
      Pi_i start at (nearly) zero, and e_s and its first four derivatives reach zero at
      t0 + T, after which q_d' = q_d (5.2) exactly. The link sags while the windup builds up
      over T; the torque stays within the limit. A new law built on a running loop starts a
      new blend from the state of that moment; a run-time parameter change instead continues
      the run (:meth:`continue_from`).
      ``startup_shape='snap'`` replaces the a0 part of p psi by a0 T^2 E(tau / T), the plan
      of :mod:`.startup` whose snap profile an LP chose over the uncertainty box (the fewest
      plants whose rotor torque along the plan exceeds the limit, docs/design.md section 4).
      ``LawOutput.e_L`` is always q_d - q against the paper's q_d.
    * ``derivative_mode='corrected'`` adds the measured link-acceleration residual d (backward
      difference of dq minus the mean model acceleration (3.42) of the two samples) to ddq_hat,
      feeds it forward at the link level as M_hat (ddq_d + alpha de_L - d) in w_hat_L (a
      one-sample disturbance observer: the link then responds as the nominal model, so the
      model-based derivatives hold on the true plant), and plans the start-up at the second
      sample, the first with a measured acceleration.
    * ``identify_link_length`` (with 'corrected'): at that second sample the law takes the
      link length from the fall, L_hat = -g f(q) / ddq at zero windup (:mod:`.length_id`), and
      where its plans by length cover L_hat, rebuilds itself (model, bounds, anti-windup copy,
      actuator check, start-up plan interpolated in the length) on it before it plans the
      start-up; ``length_note`` says what it found. One run of one joint per law.
    * ``k_I_L`` > 0 adds k_I_L int e_L dt to u_L after the start-up (x_I extended to second
      order inside the derivative stencils, so u_L_dot and u_eta_dot contain it): the observer
      does not see an actuator failure (the model uses the measured z_2); the integral restores
      the stiffness that carries the lost actuator's share.
    * ``failure_share_s`` > 0 (the actuator check, :mod:`.actuator_check`, finds a failed
      actuator): the shares s_i of eta_i = 1/2 s_i u_L - z_i (3.7) move to the actuators left
      over that time once one is found failed, and back when it delivers again
      (:mod:`.shares`); s_i = 1 (the paper's split) until then.
    * ``load_split: torque``: the motor equations (2.2)-(2.3) fitted over the start-up
      (:mod:`.motor_fit`) give each spring relative to the model's, and the shares then move to
      the ones of equal torques (:func:`.shares.balanced_shares`) instead of the paper's equal
      windups, whose torques K_bar_i z_i (4.2) follow the springs; ``split_note`` says what was
      fitted. ``load_split: travel``: the same fit, and shares whose torques are in inverse
      proportion to the springs (equal travel: the one left after either fails has the same
      windup to add).

    Shapes: one sample's states are (..., n) with any leading batch axes (none for one run);
    per-actuator quantities (..., 2, n) (actuator axis before the joint axis); gains of batch
    shape G broadcast from the right. The arithmetic of a sample runs compiled
    (:mod:`.law_kernel`, numba), one run after the other over the flattened batch, with the
    expressions and summation order of the numpy implementation it replaced (bitwise the same
    numbers for single links); this class keeps the state between samples (start-up plan,
    measured acceleration, integral) and builds the kernel's arguments once. The command clip
    of :class:`_CommandLimit` is the kernel's too (the same min/max on each u_mi), so one run's
    sample is one array in (the six states), one kernel call, and views of one array out.
    """

    _command_limit = None
    FD_STEP_S = 2e-5        # central-difference step along the state velocity [s]
    FD_STEP_DQ = 1e-5       # central-difference step in dq [rad/s] (Jacobians for the rho's)

    def __init__(self, nominal, bounds: bnd.ModelBounds, rbounds: bnd.ResidualBounds,
                 gains: Gains, trajectory: Sinusoid, sigma: float = 1e-6,
                 startup_s: float = 0.0, rho_derivative_error: bool = False,
                 windup_limit: float = 0.0, windup_rate_limit: float = 0.0,
                 slope_max=(0.0, 0.0, 0.0), regressor_sigma: float = 0.0):
        self.nominal = nominal
        self.slope_max = tuple(float(x) for x in slope_max)
        self.windup_limit = windup_limit
        self.windup_rate_limit = windup_rate_limit
        self.rho_derivative_error = rho_derivative_error
        self.bounds = bounds
        self.rbounds = rbounds
        self.gains = gains
        self.trajectory = trajectory
        self.sigma = sigma
        self.sigma_Y = regressor_sigma or sigma    # smooth |Y| of rho_L (bounds.link_residual)
        self.startup_s = startup_s
        self.links = nominal.links
        self.n = nominal.n
        a1, a2 = nominal.act1, nominal.act2
        self.inv_gamma = np.stack((1.0 / a1.gamma, 1.0 / a2.gamma))        # (2, n)
        self.gamma = np.stack((a1.gamma, a2.gamma))
        self.Kbar = np.stack((a1.K_bar, a2.K_bar))                         # (2, n)
        self.inv_KT = 1.0 / (a1.K_bar + a2.K_bar)
        self.J = np.stack((a1.J, a2.J))
        self.B = np.stack((a1.B, a2.B))
        rb = rbounds
        self.dKbar = np.stack(rb.dKbar)
        self.dJ = np.stack(rb.dJ)
        self.dB = np.stack(rb.dB)
        self.J_U = np.stack(rb.J_U)
        self._J_U_max = np.max(self.J_U, axis=1)                           # (2,), rho_pi_i
        self._J_U_over_g_max = np.max(self.J_U * self.inv_gamma, axis=1)
        self.gamma_2 = bounds.gamma_2                                     # (3.16)
        self.kTL = bounds.kbar_TL
        self.sqrt_n = math.sqrt(self.n)
        self._root_sigma = math.sqrt(sigma)
        self._acc_residual = 0.0
        self.corrected = False
        self.ff_error_terms = True
        self._prev = None       # (t, dq, ddq_hat, q, z) of the previous sample ('corrected')
        self._replanned = False  # 'corrected': start-up re-planned at the second sample
        self.params = None      # the parameter set of from_params (rebuilt on a measured length)
        self.length_plans = None  # identify_link_length: the LengthPlans, until it has measured
        self.measured_length_m = None  # the link length measured at the start-up's plan [m]
        self.identified_length_m = None  # the measured length the law was rebuilt on [m], or None
        self.length_note = None  # what the measurement of the link length gave (for the log)
        self.k_I = 0.0          # link-level integral gain k_I_L [1/s]
        self._xI = None         # (x_I, t_k, e_L(t_k)): int e_L dt since the end of the start-up
        self._t0 = None
        self._past_startup = False  # the last sample's stencil lies after the start-up
        self._start = None      # (e0, de0, a0) of the start-up reference, each (n,)
        self.plan = None        # startup_shape 'snap': the SnapPlan of the a0 part of e_s
        self._zero_arrays = {}
        self._start_rows = None  # (batch shape, start-up reference as the kernel takes it)
        self._gain_arg = {}     # batch shape -> the gains as the kernel takes them
        self._flag_args = {}    # (blend, integral) -> the kernel's flags
        self.actuator_check = None  # ActuatorCheck (anti_windup or failure_share_s) or None
        self.anti_windup = None  # ModelRecoveryAntiWindup (parameter anti_windup) or None
        self.shares = None      # ShareSchedule (parameter failure_share_s) or None: s_i = 1
        self.motor_fit = None   # MotorFit (load_split 'torque' or 'travel') or None
        self.split = 'windup'   # load_split
        self.split_note = None  # what the fit gave and the shares it set (for the log)
        kernel.warm_up()        # compiled (or loaded) now, not at the loop's first sample

    @classmethod
    def from_params(cls, p: Mapping, gains: Gains | None = None,
                    length_m: float | None = None) -> 'ModelDerivativeLaw':
        """Build from a validated controller parameter set; ``gains`` (e.g. a batch) replaces
        the gains and epsilons of ``p``. ``length_m``: a link length measured in the run
        (identify_link_length): the law is the one :meth:`_rebuild` makes on it, built so at
        once."""
        if length_m is not None:
            law = cls.from_params(LengthPlans.from_params(p).params_at(p, length_m), gains)
            law.params, law.identified_length_m = p, length_m
            return law
        law = cls._from_params(p, gains)
        law.corrected = p['derivative_mode'] == 'corrected'
        law.plan = snap_plan(p['startup_snap']) if p['startup_shape'] == 'snap' else None
        law.k_I = p['k_I_L']
        law.ff_error_terms = p['feedforward_error_terms']
        law.params = p
        if p['identify_link_length']:
            law.length_plans = LengthPlans.from_params(p)
        box = bnd.Box.from_params(p)
        if p['anti_windup'] or p['failure_share_s'] > 0.0:    # both need to know who delivers
            law.actuator_check = ActuatorCheck(law.nominal, box, p['T_m_bound_Nm'])
        if p['anti_windup']:
            law.anti_windup = ModelRecoveryAntiWindup(
                recovery_model(p), law.trajectory(0.0)[0], 1.0 / p['rate_hz'],
                p['command_limit_Nm'], law.actuator_check)
        if p['failure_share_s'] > 0.0:
            law.shares = ShareSchedule(law.Kbar, p['failure_share_s'])
        if p['load_split'] != 'windup':
            law.split = p['load_split']
            law.motor_fit = MotorFit(law.nominal, p['startup_s'], p['T_m_bound_Nm'],
                                     [box.rel('K1_Nm_per_rad'), box.rel('K2_Nm_per_rad')])
        return law

    @classmethod
    def _from_params(cls, p: Mapping, gains: Gains | None) -> 'ModelDerivativeLaw':
        nominal = law_model_from_params(p)
        bounds = bounds_from_params(p)
        rbounds = bnd.residual_bounds(nominal, bnd.Box.from_params(p), p['T_L_bound_Nm'],
                                      p['T_m_bound_Nm'], centre=model_from_params(p))
        gains = gains or gains_from_params(p)
        traj = trajectory_from_params(p)
        return cls(nominal, bounds, rbounds, gains, traj, p['sigma'], p['startup_s'],
                   p['rho_derivative_error'], p['windup_limit_rad'], p['windup_rate_limit_rad_s'],
                   p['robust_slope_max'], p['regressor_sigma'])

    # --- the compiled kernel's constant arguments (law_kernel), made once ---------------------
    #: The run a law carries from sample to sample: the start-up reference (its start time and
    #: initial errors), whether 'corrected' mode has planned it, the previous sample (t, dq,
    #: model acceleration, q, z: the measured acceleration) and the integral of e_L. Everything
    #: else is recomputed each sample (a measured link length: :meth:`continue_from`).
    RUNNING_STATE = ('_t0', '_start', '_replanned', '_prev', '_xI', 'measured_length_m')
    continues_run = False   # set by continue_from

    def continue_from(self, previous) -> bool:
        """Continue the run of ``previous``, the law before a run-time parameter change, instead
        of starting a new one at the next sample: the same start-up reference q_d' (the blend
        keeps its start time t0 and initial errors, and a blend that has ended stays ended),
        the same integral int e_L dt and the same previous sample of the measured acceleration
        (its windup (3.5) and model acceleration recomputed by this law's gear ratios and
        model: with the old ones, the residual of the first sample after a model change was
        off, and a link mass 5 % or a gear ratio 2 % off sent robust.yaml's u_m1 to the 50 N m
        limit).
        Only the gains, bounds and model change, so the commands move by what the new
        parameters change in the feedback at the present errors, not by a new start-up. A link
        length ``previous`` measured (identify_link_length) stays: this law is rebuilt on it
        if it identifies too.

        Why: a new law on a running loop plans a start-up from the state of that moment. At
        steady tracking that re-plan is not bumpless: with tuned.yaml (nominal plant, t = 2 s),
        re-building the law with the same parameters moved u_m from 1.6 to 31.6 N m within
        4 ms and |e_L| from 6e-5 to 5.2e-3 rad (test_law_continuation.py), and reset the
        integral that carries a failed actuator's share.

        Done only when ``previous`` is a ModelDerivativeLaw of the same joint count and
        derivative mode ('model' keeps no measured acceleration; 'corrected' plans at its
        second sample); otherwise nothing is taken over and the next sample starts a new
        blend. Returns whether the run continues."""
        if (type(previous) is not type(self) or previous.n != self.n
                or previous.corrected != self.corrected):
            return False
        self.keep_length(previous)
        for name in self.RUNNING_STATE:
            setattr(self, name, getattr(previous, name))
        if self.corrected and self._prev is not None:     # the previous sample by this law
            t1, dq1, _, q1, z1 = self._prev               # z = q_m - q / Gamma (3.5)
            z1 = z1 + q1[..., None, :] * (previous.inv_gamma - self.inv_gamma)
            self._prev = (t1, dq1, self._acc(q1, dq1, z1, 0.0), q1, z1)
        if self.anti_windup is not None and previous.anti_windup is not None:
            self.anti_windup.take_state(previous.anti_windup)
        if self.actuator_check is not None and previous.actuator_check is not None:
            self.actuator_check.take_state(previous.actuator_check)
        if self.shares is not None and previous.shares is not None:
            self.shares.take_state(previous.shares)
        if self.motor_fit is not None and previous.motor_fit is not None:
            self.motor_fit.take_state(previous.motor_fit)
        self.continues_run = True
        return True

    def keep_length(self, previous) -> None:
        """A link length that ``previous`` (a law this one replaces, or None) measured and was
        rebuilt on stays measured (:func:`.length_id.kept_length`): this law, if it has not
        been built on it (:func:`build_law` builds on it at once), is rebuilt on it
        (:meth:`_rebuild`) instead of measuring again."""
        length = kept_length(self.params, previous) if self.length_plans is not None else None
        if length is not None:
            self._rebuild(length)

    def _kernel_args(self) -> tuple:
        links, n = self.links, self.n
        if type(links).__name__ == 'SingleLink':
            kind = kernel.SINGLE
            lp = np.concatenate((np.broadcast_to(links.mL2, (n,)),
                                 np.broadcast_to(links.mgL, (n,)), [links.gravity]))
        else:
            kind = kernel.TWO
            lp = np.concatenate((links.theta(), [links.gravity]))
        conv = kernel.SIN if links.convention == 'sin' else kernel.COS
        traj = _trajectory_arg(self.trajectory, n)
        rb = self.rbounds
        act = np.stack((self.inv_gamma, self.Kbar, self.J, self.B, self.gamma * self.Kbar,
                        self.J * self.inv_gamma, self.dKbar, self.dJ, self.dB,
                        self.gamma * self.dKbar, self.dJ * self.inv_gamma))
        ju = np.stack((self._J_U_max, self._J_U_over_g_max))
        plan = self.plan
        snap = plan.snap if plan is not None else np.zeros(3)
        knots = plan.knots if plan is not None else np.zeros((3, 4))
        gains = _gain_matrix(self.gains, self.gamma_2)
        consts = np.array([self.sigma, self._root_sigma, self.kTL, rb.T_L_bound * self.sqrt_n,
                           rb.T_m_bound * self.sqrt_n, rb.rel_K, rb.m_L, *self.slope_max,
                           2.0 * self.windup_limit, self.windup_rate_limit, 0.0, self.startup_s,
                           0.0, self.k_I, self.FD_STEP_S, self.FD_STEP_DQ, self.sigma_Y,
                           0.0, 0.0])
        return (kind, conv, lp, traj, 2.0 * self.inv_KT, rb.delta_theta, snap, knots, act, ju,
                gains, consts)

    @functools.cached_property
    def _k(self) -> tuple:
        return self._kernel_args()

    @property
    def _gain_mat(self) -> np.ndarray:
        return self._k[10]

    def _flags(self, blend: bool) -> tuple:
        key = (blend, self._xI is not None)
        flags = self._flag_args.get(key)
        if flags is None:
            kind, conv = self._k[0], self._k[1]
            flags = self._flag_args[key] = (kind, conv, int(self.ff_error_terms), int(blend),
                                            int(self.plan is not None), int(key[1]),
                                            int(self.rho_derivative_error))
        return flags

    def _acc(self, q, dq, z, residual) -> np.ndarray:
        """Nominal link acceleration (3.42) at states (..., n), windups (..., 2, n), plus
        ``residual`` (0.0 or (..., n)): the kernel's, as the law sees it."""
        kind, conv, lp = self._k[:3]
        shape, n = q.shape, self.n
        b = shape[:-1]
        residual = (self._zeros(math.prod(b))[1] if type(residual) is float
                    else _rows(residual, b, (n,)))      # 0.0: none
        return kernel.acc_hat(kind, conv, lp, self.Kbar, _rows(q, b, (n,)), _rows(dq, b, (n,)),
                              _rows(z, b, (2, n)), residual).reshape(shape)

    def reference(self, t):
        """q_d' = q_d - e_s and its first two derivatives at the times t (array), for one
        run's start-up (the reference the law tracks; the paper's q_d (5.2) before the first
        sample or after the start-up)."""
        t = np.asarray(t, float)
        blend = self._start is not None and self.startup_s > 0.0
        start = (np.stack([np.broadcast_to(v, (self.n,)) for v in self._start])
                 if blend else np.zeros((4, self.n)))
        _, _, _, traj, _, _, snap, knots = self._k[:8]
        out = kernel.reference(np.ascontiguousarray(t.reshape(-1)), traj, blend,
                               self._t0 if blend else 0.0, self.startup_s, start,
                               self.plan is not None, snap, knots)
        shape = np.broadcast_shapes(t.shape, (self.n,))
        return tuple(o.reshape(shape) for o in out)

    def robust_term(self, y, rho, eps, slope_max=0.0):
        """y rho_s^2 / (rho_s ||y||_m + eps + rho_s^2 / s_max): (3.44) with rho_s in the
        denominator too (still >= the right-hand side of (3.48)) and, for s_max > 0, the slope at
        y = 0 capped at s_max (the sampled-data limit, see :mod:`.sampled`). Lemma B.1 then
        holds with eps + rho^2 / s_max in place of eps: the ball grows where rho is large
        instead of the loop becoming unrealisable at the sample rate. y (R, n), rho (R,)."""
        return np.stack([kernel._robust(np.ascontiguousarray(row, float), float(r), eps,
                                        slope_max, self.sigma, self._root_sigma)
                         for row, r in zip(np.asarray(y, float), np.asarray(rho, float))])

    # --- one sample ----------------------------------------------------------------------------
    def step(self, t: float, q, dq, q_m1, dq_m1, q_m2, dq_m2) -> LawOutput:
        """One sample at time t [s]; states (..., n) with any leading batch axes."""
        t = float(t)
        X = X_measured = _states(q, dq, q_m1, dq_m1, q_m2, dq_m2)
        aw = self.anti_windup
        if aw is not None:
            X = aw.recovered(X)                   # x + xi (core/anti_windup.py)
        self._advance(t, X)
        aw = self.anti_windup                     # (a law rebuilt in _advance has its own)
        shape, X3 = _batch(X, self._gain_mat)
        out, rho = self._kernel_step(t, X3, shape)
        law_out = _law_output(out, rho, shape, X, self.gamma_2)
        if self._xI is not None and self._xI[2] is None:
            self._xI = (self._xI[0], t, law_out.e_L)
        if aw is not None:                        # the limit, and e_L of the measured x
            aw.command(law_out)
        check = self.actuator_check
        if check is not None:                     # the command as sent, the measured x
            sent = command_pair(law_out.u_m)
            check.update(t, X_measured, sent)
            fit = self.motor_fit
            if fit is not None and fit.update(t, X_measured, sent, check.failed):
                self._balance()                   # a verdict of the fit: the split's shares
            if self.shares is not None and check.failed is not None:
                self.shares.retarget(t, check.failed)         # from the next sample on
        return law_out

    def _balance(self) -> None:
        """The shares of load_split for the springs fitted (K_bar_i / K_bar_hat_i, core/
        motor_fit.py) on the joints whose fit has its verdict, from the next sample on
        (load_split 'torque' or 'travel', core/shares.py); 1 on the others, as before any
        base."""
        fit = self.motor_fit
        base = np.where(fit.decided()[None], balanced_shares(self.Kbar, fit.kappa(), self.split),
                        1.0)
        self.shares.set_base(base)
        if fit.done and base.ndim == 2:           # one run: the note for the node's log
            self.split_note = self._split_text(base)

    def _split_text(self, base: np.ndarray) -> str:
        """What the fit found for each joint of one run and the shares ``base`` (2, n) set."""
        fit = self.motor_fit
        why = fit.not_taken()
        ratio, bound = fit.relative()
        joints = []
        for j in range(base.shape[1]):
            took = f'{np.max(fit.decided_at[:, 0, j]) - fit.t0:.3g} s'
            reasons = [f'actuator {i + 1} {NOT_TAKEN[why[i, j]]}' for i in (0, 1) if why[i, j]]
            if reasons:
                joints.append(f"joint {j + 1} not taken after {took} ({', '.join(reasons)}): the "
                              f"model's springs kept, s_i {base[0, j]:.3g}, {base[1, j]:.3g}")
                continue
            fitted = ', '.join(f'{ratio[i, j]:.3g} +/- {bound[i, j]:.2g}' for i in (0, 1))
            joints.append(f'joint {j + 1} over {took}, K_bar_i / K_bar_hat_i {fitted}: s_i for '
                          f'{SPLITS[self.split]} {base[0, j]:.3g}, {base[1, j]:.3g}')
        return (f'springs fitted from t = {fit.t0:.3f} s (actuator 1, 2; +/- the bound on the '
                'error from T_m_bound; used clipped to the box): ' + '; '.join(joints)
                + f' (shares over {self.shares.duration:g} s)')

    def _advance(self, t: float, X: np.ndarray) -> None:
        """The state the law keeps between samples, at the sample (t, X): the integral of e_L,
        the measured acceleration residual ('corrected') and, at the first sample, the
        start-up reference."""
        q, dq = X[0], X[1]
        if (self.k_I > 0.0 and self._t0 is not None and (self._replanned or not self.corrected)
                and t >= self._t0 + self.startup_s):      # int e_L dt after the start-up
            x_I = (np.zeros_like(q) if self._xI is None
                   else self._xI[0] + (t - self._xI[1]) * self._xI[2])
            self._xI = (x_I, t, None)                      # e_L(t) from the kernel, in step
        ddq_hat = None
        if self.corrected or self._t0 is None:
            z = _pair(X[2], X[4]) - q[..., None, :] * self.inv_gamma     # (3.5), (..., 2, n)
        if self.corrected:
            self._acc_residual = 0.0
            model_acc = self._acc(q, dq, z, 0.0)
            if self._prev is not None and t > self._prev[0]:
                t1, dq1, acc1, q1, z1 = self._prev
                measured = (dq - dq1) / (t - t1)          # at (t + t1) / 2
                if (self.length_plans is not None and not self._replanned
                        and self._identify(0.5 * (q + q1), 0.5 * (z + z1), measured)):
                    model_acc, acc1 = (self._acc(*x, 0.0) for x in ((q, dq, z), (q1, dq1, z1)))
                self._acc_residual = measured - 0.5 * (model_acc + acc1)
                if not self._replanned:   # the first measured acceleration: plan the start-up
                    self._replanned = True
                    self._t0 = None
            self._prev = (t, dq.copy(), model_acc, q.copy(), z.copy())
            ddq_hat = model_acc + self._acc_residual
        h = self.FD_STEP_S
        if self._t0 is None:            # first sample: the start-up reference
            self._t0 = t                # model link jerk: d/dt ddq_hat along the state velocity
            dz = _pair(X[3], X[5]) - dq[..., None, :] * self.inv_gamma
            if ddq_hat is None:
                ddq_hat = self._acc(q, dq, z, self._acc_residual)
            ddq_p, ddq_m = (self._acc(q + sg * h * dq, dq + sg * h * ddq_hat, z + sg * h * dz,
                                      self._acc_residual) for sg in (1.0, -1.0))
            q_d0, dq_d0, ddq_d0, dddq_d0 = self.trajectory(t)
            self._start = (q_d0 - q, dq_d0 - dq, ddq_d0 - ddq_hat,
                           dddq_d0 - (ddq_p - ddq_m) / (2.0 * h))
            self._start_rows = None
        # every stencil time (within 2 h of t) past the start-up: no blend
        self._past_startup = t - self._t0 >= self.startup_s + 3.0 * h

    def _identify(self, q, z, ddq) -> bool:
        """identify_link_length at the second sample: the link length from the fall
        (:func:`.length_id.fall_length`) at the mean q, z of the two samples and the measured
        acceleration ddq; where the plans cover it, the law is rebuilt on it. Returns whether
        it was (``length_note`` says what was found either way).

        One joint; a batch of runs only if every run measures the same length (the model is
        rebuilt on one length): runs of one plant under other gains do
        (:data:`.length_id.LENGTH_DECIMALS`)."""
        if q.shape[-1] != 1:
            raise ValueError('identify_link_length: one joint per law (the model is rebuilt on '
                             f'its length); got states of shape {q.shape}')
        links, plans = self.nominal.links, self.length_plans
        self.length_plans = None                  # measured once, at the start-up's plan
        f_q = trig(links.convention, q).reshape(-1)
        windup = np.abs(np.sum(self.Kbar * z, axis=(-2, -1))).reshape(-1)
        g_q = np.abs(links.gravity_torque(q)).reshape(-1)
        found = [fall_length(float(f), float(a), links.gravity, float(w), float(g))
                 for f, a, w, g in zip(f_q, ddq.reshape(-1), windup, g_q)]
        lengths = {L for L, _ in found}
        if len(lengths) > 1:
            raise ValueError('identify_link_length: the runs of a batch share one law, rebuilt '
                             'on one length, but they measured different ones: '
                             + ', '.join(sorted(f'{L} m' for L in lengths)))
        L, why = found[0]
        if L is None:
            self.length_note = f'link length not measured: {why}; the config stays'
            return False
        self.measured_length_m = L
        if not plans.covers(L):
            self.length_note = (f'link length {L:.5g} m measured from the first fall, outside the '
                                f'plans by length [{plans.lengths[0]:g}, {plans.lengths[-1]:g}] '
                                'm; the config stays')
            return False
        self._rebuild(L)                    # measured_length_m goes with the run
        self.length_note = (f'link length {L:.5g} m measured from the first fall; model, bounds '
                            'and start-up plan rebuilt on it (model link mass '
                            f'{float(self.nominal.links.mass[0]):.4g} kg, position '
                            f'{plans.mass_position(L):+.3g} in the box)')
        return True

    def _rebuild(self, length: float) -> None:
        """This law becomes the one of its parameters with the link length ``length`` and the
        start-up plan of its plans by length at it (:meth:`from_params` with ``length_m``),
        continuing the run (:meth:`continue_from`). The same object, so the node and the
        simulators keep their reference to it."""
        new = type(self).from_params(self.params, self.gains, length_m=length)
        new.continue_from(self)
        new.continues_run = self.continues_run
        new.command_limit = self.command_limit
        self.__dict__ = new.__dict__

    def _kernel_step(self, t: float, X: np.ndarray, shape: tuple) -> tuple:
        """The kernel's sample for the states X (6, B, n), C-contiguous, of the batch
        ``shape``: its outputs out (B, N_OUT, n) and out_rho (B, 6) (see law_kernel.step)."""
        B, n = X.shape[1], self.n
        kind, conv, lp, traj, two_inv_KT, delta, snap, knots, act, ju, gains, c = self._k
        zeros = self._zeros(B)
        blend = self._start is not None and self.startup_s > 0.0 and not self._past_startup
        start = self._start_arg(shape) if blend else zeros[0]
        c[kernel.T0] = self._t0         # c: this law's constants, the per-sample ones set here
        x_I = zeros[1]
        if self._xI is not None:
            c[kernel.TK] = self._xI[1]
            x_I = _rows(self._xI[0], shape, (n,))
        residual = (zeros[1] if type(self._acc_residual) is float
                    else _rows(self._acc_residual, shape, (n,)))
        out = np.empty((B, kernel.N_OUT, n))       # u_m, eta, u_eta, Pi, r_L, u_L, ...
        out_rho = np.empty((B, 6))
        kernel.step(t, X, self._flags(blend), c, lp, traj, two_inv_KT, delta, snap, knots, act,
                    ju, self._gain_rows(shape), start, x_I, residual, self._share_arg(t, shape),
                    out, out_rho)
        return out, out_rho

    def _share_arg(self, t: float, shape: tuple) -> np.ndarray:
        """The shares of (3.7) at t, their rates and curvatures as the kernel takes them,
        (B, 6, n) (core/shares.py); the paper's split (1, 1, 0, ...) until one has changed."""
        if self.shares is None or self.shares.ramp is None:
            return self._zeros(math.prod(shape))[2]
        return self.shares.kernel_rows(t, shape, self.n)

    def _start_arg(self, shape: tuple) -> np.ndarray:
        """The start-up reference's (e0, de0, a0, j0) as the kernel takes them, (B, 4, n); made
        once per start-up."""
        if self._start_rows is None or self._start_rows[0] != shape:
            self._start_rows = (shape, _rows(np.stack(np.broadcast_arrays(*self._start),
                                                      axis=-2), shape, (4, self.n)))
        return self._start_rows[1]

    def _zeros(self, B: int) -> tuple:
        """Zero arrays (B, 4, n) and (B, n) for inputs the kernel does not use this sample, and
        the paper's shares (B, 6, n) (1, 1, then zero rates and curvatures), made once per batch
        size (writeable: numba compiles read-only arrays as another signature)."""
        z = self._zero_arrays.get(B)
        if z is None:
            paper_shares = np.zeros((B, 6, self.n))
            paper_shares[:, :2] = 1.0
            z = self._zero_arrays[B] = (np.zeros((B, 4, self.n)), np.zeros((B, self.n)),
                                        paper_shares)
        return z

    @property
    def command_limit(self):
        """|u_mi| limits (2,) [N m] or None (:class:`_CommandLimit`); applied in the kernel."""
        return self._command_limit

    @command_limit.setter
    def command_limit(self, limit) -> None:
        self._command_limit = limit           # with anti-windup, the limit is applied there
        self._k[-1][kernel.LIM:kernel.LIM + 2] = (
            0.0 if limit is None or self.anti_windup is not None else limit)


# =============================================================================================
# law 'pd_gravity': the baseline a user might pick instead
# =============================================================================================

class BaselineLaw(_CommandLimit):
    """PD plus gravity compensation from the nominal model, split equally between actuators.

    The PD acts on the motor angle referred to the link, theta = (Gamma_1 q_m1 + Gamma_2 q_m2)
    / 2 (collocated with the torque, so it cannot destabilise the flexible transmission, unlike
    a PD on the link angle with gains above the spring stiffness), towards theta_d = q_d +
    K_bar_hat_T^-1 G_hat(q_d) (the motor angle that holds q_d against nominal gravity):
    tau = G_hat(q) + K_p (theta_d - theta) + K_d (dq_d - dtheta). Actuator i is commanded
    u_mi = Gamma_i tau / 2, the torque that holds its share tau / 2 through its transmission at
    rest (K_bar_i z_i = u_mi / Gamma_i from (2.2)). Same :meth:`step` and :class:`LawOutput` as
    the robust law: e_L, de_L, r_L = alpha e_L + de_L are reported, u_L is the link torque demand
    tau, and what does not exist here (eta_i, u_eta_i, Pi_i, the rho's, gamma_2, ||x||) is
    zeros (vectors) and nan (scalars).
    """

    def __init__(self, nominal, kp, kd, alpha: float, trajectory: Sinusoid):
        self.nominal = nominal
        self.links = nominal.links
        self.kp = np.asarray(kp, float)
        self.kd = np.asarray(kd, float)
        self.alpha = alpha
        self.trajectory = trajectory
        a1, a2 = nominal.act1, nominal.act2
        self.g1, self.g2 = a1.gamma, a2.gamma
        self.inv_KT = 1.0 / (a1.K_bar + a2.K_bar)
        self.half_gamma = (0.5 * a1.gamma, 0.5 * a2.gamma)
        self._zero = np.zeros(nominal.n)

    @classmethod
    def from_params(cls, p: Mapping) -> 'BaselineLaw':
        return cls(law_model_from_params(p), np.asarray(p['pd_kp'], dtype=float),
                   np.asarray(p['pd_kd'], dtype=float), p['alpha_per_s'],
                   trajectory_from_params(p))

    def step(self, t: float, q, dq, q_m1, dq_m1, q_m2, dq_m2) -> LawOutput:
        q_d, dq_d, _, _ = self.trajectory(t)
        e_L = q_d - q
        de_L = dq_d - dq
        theta = 0.5 * (self.g1 * q_m1 + self.g2 * q_m2)
        dtheta = 0.5 * (self.g1 * dq_m1 + self.g2 * dq_m2)
        theta_d = q_d + self.inv_KT * self.links.gravity_torque(q_d)
        tau = (self.links.gravity_torque(q) + self.kp * (theta_d - theta)
               + self.kd * (dq_d - dtheta))
        z, nan = self._zero, math.nan
        return self._limited(LawOutput(
            q_d, dq_d, e_L, de_L, self.alpha * e_L + de_L, tau, (z, z), (z, z), (z, z),
            (self.half_gamma[0] * tau, self.half_gamma[1] * tau), nan, (nan, nan), (nan, nan),
            nan, nan))


def build_law(p: Mapping, gains: Gains | None = None, replaces=None):
    """The law object the parameters select: 'law' x 'derivative_mode' (params.CONTROLLER_PARAMS).

    'robust' + 'zero': :class:`RobustLaw` (the paper's Section V shortcut, unchanged);
    'robust' + 'model' or 'corrected': :class:`ModelDerivativeLaw`; 'pd_gravity':
    :class:`BaselineLaw`. ``gains`` (a batch, say) replaces the gains and epsilons of ``p``
    (robust law only); 'command_limit_Nm' clips the commands (:class:`_CommandLimit`).
    ``replaces``: the law this one is to replace on a running loop (a run-time parameter
    change), of which only a link length it measured (identify_link_length) is taken: the law
    is built on it at once (one build, not one on the config's length and then a rebuild), as
    :func:`continue_run` would rebuild it at the change. The run itself (the
    start-up reference, the integral) is taken over by :func:`continue_run`, which is cheap,
    so a change's law can be built between samples (core/transfer.py).
    """
    if p['law'] == 'pd_gravity':
        if gains is not None:
            raise ValueError("gains and epsilons apply to law 'robust', not 'pd_gravity'")
        law = BaselineLaw.from_params(p)
    elif p['derivative_mode'] in ('model', 'corrected'):
        law = ModelDerivativeLaw.from_params(p, gains, length_m=kept_length(p, replaces))
    else:
        law = RobustLaw.from_params(p, gains)
    limit = np.asarray(p['command_limit_Nm'], float)
    if np.any(limit > 0.0):
        law.command_limit = limit
    return law


def continue_run(law, previous) -> bool:
    """``law`` continues the run of ``previous``, the law it replaces on a running loop
    (:meth:`ModelDerivativeLaw.continue_from`); the other laws keep nothing between samples.
    Returns whether the run continues."""
    return isinstance(law, ModelDerivativeLaw) and law.continue_from(previous)


def make_law(p: Mapping, gains: Gains | None = None, previous=None):
    """:func:`build_law` (``p``, ``gains``) continuing the run of ``previous`` where given (the
    law it replaces on a running loop: :func:`continue_run`)."""
    law = build_law(p, gains, replaces=previous)
    if previous is not None:
        continue_run(law, previous)
    return law
