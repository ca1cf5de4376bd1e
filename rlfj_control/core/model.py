"""The RLFJ model with two actuators per joint, (2.1)-(2.4). ROS-free.

State layout used everywhere (plant, offline simulator, tests): a flat vector of 6 n values,
``x = [q, dq, q_m1, dq_m1, q_m2, dq_m2]``, each block one entry per joint.

Leading batch axes: every state-like argument may be an array (..., n) (or (..., 6 n) for x),
and the model parameters (link mass and length, J_i, B_i, K_i) arrays (..., n) that broadcast
against it: one call evaluates a batch of plants at a batch of points (the batch simulator,
:mod:`rlfj_sim.batch`); a single plant and point is the batch of none.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import cached_property
from typing import Mapping

import numpy as np


def _trig(convention: str):
    return np.sin if convention == 'sin' else np.cos


def trig(convention: str, q):
    """sin q ('sin') or cos q ('cos') of an array (numpy), or of one float (math, for the
    float paths of one joint; nan for a non-finite q, as numpy gives, where math raises)."""
    if type(q) is float:
        if not math.isfinite(q):
            return math.nan
        return math.sin(q) if convention == 'sin' else math.cos(q)
    return _trig(convention)(q)


def _matvec(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """A x over the last axes: A (..., n, n), x (..., n)."""
    return np.einsum('...ij,...j->...i', A, x)


@dataclass(frozen=True)
class SingleLink:
    """A revolute link with a point mass at its tip, the paper's Section V arm.

    M(q) = m L^2, V_m = 0, G(q) = m g L sin q ('sin') or m g L cos q ('cos'); one entry per
    joint (the joints of a 'single_link' model are uncoupled). Friction F is neglected, as in
    Section V.

    Linear in the base parameters theta = [m_j L_j^2 (every joint), m_j L_j (every joint)]:
    M a + V_m v + G = Y(q, dq, v, a) theta (:meth:`regressor_b`), which is how the bounds of
    Section III-D are built from the parameter box.
    """

    mass: np.ndarray
    length: np.ndarray
    gravity: float
    convention: str = 'sin'

    @property
    def n(self) -> int:
        return int(np.shape(self.mass)[-1])

    # evaluated once (frozen: cached_property fills the instance dict)
    @cached_property
    def mL2(self) -> np.ndarray:
        """m L^2 per joint [kg m^2]: the constant M of (2.1)."""
        return self.mass * self.length ** 2

    @cached_property
    def mgL(self) -> np.ndarray:
        """m g L per joint [N m]: the amplitude of G(q) (2.1)."""
        return self.mass * self.gravity * self.length

    def inertia(self, q: np.ndarray) -> np.ndarray:
        """M(q) (2.1), an n x n matrix."""
        return np.diag(self.mL2)

    def coriolis(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """V_m(q, dq) (2.1), an n x n matrix (zero for uncoupled single links)."""
        return np.zeros((self.n, self.n))

    def gravity_torque(self, q: np.ndarray) -> np.ndarray:
        """G(q) (2.1), q (..., n), or one joint's float (with math, see :meth:`as_floats`)."""
        return self.mgL * trig(self.convention, q)

    def as_floats(self) -> 'SingleLink':
        """This link of one joint with Python floats for its parameters and m L^2, m g L (the
        values the arrays hold, not recomputed): the same expressions then run on floats, one
        sample without a numpy call per operation (the plant's step, :mod:`rlfj_sim.plant`)."""
        if np.shape(self.mass) != (1,):
            raise ValueError(f'SingleLink.as_floats: one joint only, not {np.shape(self.mass)}')
        out = SingleLink(float(self.mass[0]), float(self.length[0]), self.gravity, self.convention)
        out.__dict__.update(mL2=float(self.mL2[0]), mgL=float(self.mgL[0]))
        return out

    def forward(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Link acceleration solving M(q) ddq = tau - V_m dq - G (2.1), (..., n)."""
        return (tau - self.gravity_torque(q)) / self.mL2

    # --- batched forms (arrays of shape (..., n): many points at once), used by the law -----
    def theta(self) -> np.ndarray:
        """Base parameters [m L^2 per joint, m L per joint]."""
        return np.concatenate((self.mL2, self.mass * self.length))

    def with_params(self, mass, length) -> 'SingleLink':
        return SingleLink(np.asarray(mass, float), np.asarray(length, float), self.gravity,
                          self.convention)

    def inertia_b(self, q: np.ndarray) -> np.ndarray:
        """M(q) at the points q (..., n): (..., n, n)."""
        n = q.shape[-1]
        out = np.zeros(np.broadcast_shapes(q.shape, np.shape(self.mass)) + (n,))
        idx = np.arange(n)
        out[..., idx, idx] = self.mL2
        return out

    def coriolis_b(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """V_m(q, dq) at the points q (..., n): (..., n, n) (zero)."""
        return np.zeros(q.shape + q.shape[-1:])

    def gravity_b(self, q: np.ndarray) -> np.ndarray:
        """G(q) at the points q (..., n)."""
        return self.mgL * _trig(self.convention)(q)

    def forward_b(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """ddq = M^-1 (tau - V_m dq - G) at the points (..., n) (3.42)."""
        return (tau - self.gravity_b(q)) / self.mL2

    def mv_b(self, q: np.ndarray, dq: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """M(q) a + V_m(q, dq) v + G(q) at the points (..., n)."""
        return self.mL2 * a + self.gravity_b(q)

    def regressor_b(self, q: np.ndarray, dq: np.ndarray, v: np.ndarray,
                    a: np.ndarray) -> np.ndarray:
        """Y with M a + V_m v + G = Y theta at the points (..., n): (..., n, 2 n)."""
        n = q.shape[-1]
        Y = np.zeros(q.shape[:-1] + (2 * n * n,))     # rows of Y side by side
        step = 2 * n + 1                               # Y[j, j] and Y[j, n + j]: basic slices
        Y[..., 0:n * step:step] = a
        Y[..., n::step] = self.gravity * _trig(self.convention)(q)
        return Y.reshape(q.shape + (2 * n,))


@dataclass(frozen=True)
class TwoLink:
    """A 2-link planar arm in a vertical plane, point masses m_1, m_2 at the link tips.

    M(q) = [[m1 L1^2 + m2 (L1^2 + L2^2 + 2 L1 L2 c2), m2 (L2^2 + L1 L2 c2)],
            [m2 (L2^2 + L1 L2 c2),                    m2 L2^2]],
    V_m(q, dq) = m2 L1 L2 s2 [[-dq2, -(dq1 + dq2)], [dq1, 0]] (Christoffel symbols of M, so
    M_dot - 2 V_m is skew-symmetric, Property 2 (2.6)),
    G(q) = g [(m1 + m2) L1 f(q1) + m2 L2 f(q1 + q2), m2 L2 f(q1 + q2)] with f = sin (q = 0
    hanging down) or cos (q = 0 horizontal), the 'gravity_convention'.
    Base parameters theta = [m1 L1^2, m2 L1^2, m2 L2^2, m2 L1 L2, m1 L1, m2 L1, m2 L2].
    """

    mass: np.ndarray
    length: np.ndarray
    gravity: float
    convention: str = 'sin'

    n = 2

    def theta(self) -> np.ndarray:
        """Base parameters (..., 7) for masses and lengths (..., 2)."""
        return self._theta

    @cached_property
    def _theta(self) -> np.ndarray:
        m1, m2 = self.mass[..., 0], self.mass[..., 1]
        l1, l2 = self.length[..., 0], self.length[..., 1]
        return np.stack([m1 * l1 ** 2, m2 * l1 ** 2, m2 * l2 ** 2, m2 * l1 * l2,
                         m1 * l1, m2 * l1, m2 * l2], axis=-1)

    def with_params(self, mass, length) -> 'TwoLink':
        return TwoLink(np.asarray(mass, float), np.asarray(length, float), self.gravity,
                       self.convention)

    def inertia_b(self, q: np.ndarray) -> np.ndarray:
        th = self.theta()
        c2 = np.cos(q[..., 1])
        m11 = th[..., 0] + th[..., 1] + th[..., 2] + 2.0 * th[..., 3] * c2
        out = np.empty(m11.shape + (2, 2))
        out[..., 0, 0] = m11
        out[..., 0, 1] = out[..., 1, 0] = th[..., 2] + th[..., 3] * c2
        out[..., 1, 1] = th[..., 2]
        return out

    def coriolis_b(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        h = self.theta()[..., 3] * np.sin(q[..., 1])
        out = np.zeros(np.broadcast_shapes(h.shape, dq.shape[:-1]) + (2, 2))
        out[..., 0, 0] = -h * dq[..., 1]
        out[..., 0, 1] = -h * (dq[..., 0] + dq[..., 1])
        out[..., 1, 0] = h * dq[..., 0]
        return out

    def gravity_b(self, q: np.ndarray) -> np.ndarray:
        th, f = self.theta(), _trig(self.convention)
        f1, f12 = f(q[..., 0]), f(q[..., 0] + q[..., 1])
        g = self.gravity
        return np.stack((g * ((th[..., 4] + th[..., 5]) * f1 + th[..., 6] * f12),
                         g * th[..., 6] * f12), axis=-1)

    def mv_b(self, q, dq, v, a):
        M = self.inertia_b(q)
        V = self.coriolis_b(q, dq)
        return _matvec(M, a) + _matvec(V, v) + self.gravity_b(q)

    def forward_b(self, q, dq, tau):
        rhs = tau - _matvec(self.coriolis_b(q, dq), dq) - self.gravity_b(q)
        return np.linalg.solve(self.inertia_b(q), rhs[..., None])[..., 0]

    def regressor_b(self, q, dq, v, a):
        c2, s2 = np.cos(q[..., 1]), np.sin(q[..., 1])
        f = _trig(self.convention)
        g1, g12 = self.gravity * f(q[..., 0]), self.gravity * f(q[..., 0] + q[..., 1])
        Y = np.zeros(q.shape[:-1] + (2, 7))
        Y[..., 0, 0] = Y[..., 0, 1] = a[..., 0]
        Y[..., 0, 2] = Y[..., 1, 2] = a[..., 0] + a[..., 1]
        Y[..., 0, 3] = (2 * c2 * a[..., 0] + c2 * a[..., 1]
                        - s2 * dq[..., 1] * v[..., 0] - s2 * (dq[..., 0] + dq[..., 1]) * v[..., 1])
        Y[..., 1, 3] = c2 * a[..., 0] + s2 * dq[..., 0] * v[..., 0]
        Y[..., 0, 4] = Y[..., 0, 5] = g1
        Y[..., 0, 6] = Y[..., 1, 6] = g12
        return Y

    # --- the same names as SingleLink (every form takes leading batch axes) ------------------
    def inertia(self, q):
        return self.inertia_b(np.asarray(q, float))

    def coriolis(self, q, dq):
        return self.coriolis_b(np.asarray(q, float), np.asarray(dq, float))

    def gravity_torque(self, q):
        return self.gravity_b(np.asarray(q, float))

    def forward(self, q, dq, tau):
        return self.forward_b(np.asarray(q, float), np.asarray(dq, float), tau)


LINK_MODELS = {'single_link': SingleLink, 'two_link': TwoLink}


@dataclass(frozen=True)
class Actuator:
    """One actuator per joint (index i of the paper): diagonal J_i, B_i, K_i, Gamma_i."""

    J: np.ndarray
    B: np.ndarray
    K: np.ndarray
    gamma: np.ndarray

    @property
    def K_bar(self) -> np.ndarray:
        """Modified stiffness K_bar_i = K_i Gamma_i (2.4)."""
        return self.K * self.gamma

    def as_floats(self) -> 'Actuator':
        """This actuator of one joint with Python floats (see SingleLink.as_floats)."""
        return Actuator(*(float(np.asarray(v).reshape(-1)[0]) for v in
                          (self.J, self.B, self.K, self.gamma)))


@dataclass(frozen=True)
class RLFJModel:
    """Links plus two actuators per joint: the dynamics (2.1)-(2.3)."""

    links: object     # SingleLink or TwoLink
    act1: Actuator
    act2: Actuator

    @property
    def n(self) -> int:
        return self.links.n

    def windup(self, q: np.ndarray, q_m1: np.ndarray, q_m2: np.ndarray):
        """z_i = q_mi - Gamma_i^-1 q (3.5)."""
        return q_m1 - q / self.act1.gamma, q_m2 - q / self.act2.gamma

    def spring_torques(self, q, q_m1, q_m2):
        """tau_i = K_bar_i z_i (4.2): the torque each actuator supplies to the link."""
        z1, z2 = self.windup(q, q_m1, q_m2)
        return self.act1.K_bar * z1, self.act2.K_bar * z2

    def derivative(self, x: np.ndarray, u1: np.ndarray, u2: np.ndarray,
                   T_L: np.ndarray, T_m1: np.ndarray, T_m2: np.ndarray) -> np.ndarray:
        """dx/dt of (2.1)-(2.3) for applied actuator torques u1, u2 and disturbances;
        x (..., 6 n), the others (..., n)."""
        return np.concatenate(self.derivative_blocks(split_state(x, self.n), u1, u2, T_L, T_m1,
                                                     T_m2), axis=-1)

    def derivative_blocks(self, x: tuple, u1, u2, T_L, T_m1, T_m2) -> tuple:
        """dx/dt of (2.1)-(2.3) by blocks: x = (q, dq, q_m1, dq_m1, q_m2, dq_m2), each (..., n)
        or, for the model of :meth:`as_floats`, each a float; returns the same blocks."""
        q, dq, q_m1, dq_m1, q_m2, dq_m2 = x
        tau1, tau2 = self.spring_torques(q, q_m1, q_m2)
        ddq = self.links.forward(q, dq, tau1 + tau2 - T_L)                       # (2.1)
        a1, a2 = self.act1, self.act2
        ddq_m1 = (u1 - a1.B * dq_m1 - a1.gamma * tau1 - T_m1) / a1.J             # (2.2)
        ddq_m2 = (u2 - a2.B * dq_m2 - a2.gamma * tau2 - T_m2) / a2.J             # (2.3)
        return dq, ddq, dq_m1, ddq_m1, dq_m2, ddq_m2

    def as_floats(self) -> 'RLFJModel | None':
        """The model of one single-link joint on Python floats (same values), or None for
        any other (more joints, a batch of plants, the 2-link arm)."""
        if type(self.links) is not SingleLink or np.shape(self.links.mass) != (1,) or any(
                np.shape(v) != (1,) for a in (self.act1, self.act2)
                for v in (a.J, a.B, a.K, a.gamma)):
            return None
        return replace(self, links=self.links.as_floats(), act1=self.act1.as_floats(),
                       act2=self.act2.as_floats())


def split_state(x: np.ndarray, n: int) -> tuple:
    """(q, dq, q_m1, dq_m1, q_m2, dq_m2) of states x (..., 6 n): views, each (..., n)."""
    return tuple([x[..., k * n:(k + 1) * n] for k in range(6)])


def model_from_params(p: Mapping) -> RLFJModel:
    """Build the model from a validated parameter set (see params.MODEL_PARAMS)."""
    arr = lambda name: np.asarray(p[name], dtype=float)  # noqa: E731
    kind = LINK_MODELS[p.get('model', 'single_link')]
    if kind is TwoLink and len(p['link_mass_kg']) != 2:
        raise ValueError("model 'two_link' needs exactly two joints")
    links = kind(arr('link_mass_kg'), arr('link_length_m'), float(p['gravity_mps2']),
                 p['gravity_convention'])
    acts = [Actuator(arr(f'J{i}_kgm2'), arr(f'B{i}_Nms_per_rad'), arr(f'K{i}_Nm_per_rad'),
                     arr(f'gear_ratio_{i}')) for i in (1, 2)]
    return RLFJModel(links, *acts)


def initial_state(model: RLFJModel, q0, dq0) -> np.ndarray:
    """State with the rotors at zero windup: q_mi = q / Gamma_i, dq_mi = dq / Gamma_i."""
    q0 = np.asarray(q0, dtype=float)
    dq0 = np.asarray(dq0, dtype=float)
    g1, g2 = model.act1.gamma, model.act2.gamma
    return np.concatenate((q0, dq0, q0 / g1, dq0 / g1, q0 / g2, dq0 / g2))
