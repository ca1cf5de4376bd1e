"""Model-recovery anti-windup at the command limit (parameter ``anti_windup``).

Why: the law (3.15) is a high-gain cascade that assumes its command reaches the actuator. In the
start-up of a heavy plant of the +/-50 % box the command exceeds the actuators' rating; the
clipped torque leaves the link behind the law's plan, the errors of every level grow and the
cascade's commands run away (docs/design.md section 4: robust.yaml's 39 diverging plants all
diverge through the limit, none without it).

What (model recovery anti-windup, Zaccarian & Teel, "Modern Anti-windup Synthesis", 2011,
ch. 3): a copy of the model (2.1)-(2.3), linearised about the start of the trajectory, is driven
by the torque the limit took away,

    xi' = (A - B K) xi + B delta,   delta = u_c + v - sat(u_c + v),   v = K xi,

with u_c the law's command, v = K xi added to it and K an LQR gain of (A, B). xi is the part of
the state the missing torque would have made: the law is fed x + xi, the state of the model
plant that got every N m it asked for, so its errors and integral do not wind up; as xi returns
to 0 through v, the plant is steered onto that state. Without saturation delta = 0, xi stays 0
and the law's output is the plain law's, bit for bit. e_L and de_L in the output are the
measured ones (x, not x + xi); the law's internal signals (r_L, eta_i, Pi_i) are those of x + xi.

The model copy is the law's nominal model with the box's heaviest link (link mass and length at
+u_k, :func:`recovery_model`): K designed for the slowest link of the box recovers gently enough
for it and for every lighter one (measured on check_issue3's 276 plants with robust.yaml: 2 runs
diverge, against 18 with the nominal link; docs/design.md section 4).

An actuator that fails unnoticed (the paper's scenario, 3 s) leaves its loop commanding up to the
limit while its rotor gets nothing; counted as a deficit, that command would be taken for torque
the link had got. :class:`.actuator_check.ActuatorCheck` tells which actuators deliver: a failed
one's deficit is not counted, and from then on K and the model copy are those of the actuators
that are left (B without the failed columns). Nor is the deficit of one that breaks the check's
rule but has not yet done so for hold_s (``suspect``): in the paper's scenario the failed
actuator's loop reaches the limit within 10 ms, before it counts as failed at 20 ms; counted,
that deficit reached the actuator left through v = K xi as well, and on the m+ L+ K1+ K2-
corners with load_split travel the failure figure was 0.052 rad with it, 0.035 rad without
(docs/design.md section 4, "Equal travel").
"""
from __future__ import annotations

import functools

import numpy as np
import scipy.linalg

from .bounds import Box
from .model import model_from_params

#: LQR weights of K: Q = diag(Q_LINK on q, 1 on the other five blocks), R = R_INPUT I, and
#: R_FAILED I once an actuator is found failed. Measured on the 49 plants of check_issue3 that
#: robust.yaml fails (scratch runs, docs/design.md section 4): with R_INPUT for every pattern,
#: 1e-3 / 1e-2 / 3e-2 / 0.1 / 1 left 5 / 2 / 1 / 0 / 4 runs diverged, but 0.1 lets the worst
#: both-actuator run grow to 0.96 rad (0.51 at 1e-2); 1e-2 with 0.1 after a failure: 0 diverged.
Q_LINK = 100.0
R_INPUT = 1e-2
R_FAILED = 1e-1
#: the finite-difference step of the linearisation of (2.1)-(2.3) [state units]
LINEARISE_STEP = 1e-6


def recovery_model(p):
    """The model of the copy: the law's nominal model of the parameter set ``p`` with the link
    mass and length at the top of the box, m (1 + u_m), L (1 + u_L)."""
    box = Box.from_params(p)
    return model_from_params(dict(
        p, link_mass_kg=[m * (1.0 + box.mass) for m in p['link_mass_kg']],
        link_length_m=[v * (1.0 + box.rel('link_length_m')) for v in p['link_length_m']]))


def linearised_model(model, q0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(A (6n, 6n), B (6n, 2n)) of (2.1)-(2.3) at rest at q0 with zero windup, x in the layout
    [q, dq, q_m1, dq_m1, q_m2, dq_m2], u = [u_1, u_2] (each n); central differences (the model
    is affine in u, so B is exact)."""
    n = model.n
    q0 = np.asarray(q0, dtype=float).reshape(n)
    x0 = np.concatenate((q0, np.zeros(n), q0 / model.act1.gamma, np.zeros(n),
                         q0 / model.act2.gamma, np.zeros(n)))
    zero = np.zeros(n)

    def f(x, u):
        return model.derivative(x, u[:n], u[n:], zero, zero, zero)

    h = LINEARISE_STEP
    A = np.empty((6 * n, 6 * n))
    for k in range(6 * n):
        dx = np.zeros(6 * n)
        dx[k] = h
        A[:, k] = (f(x0 + dx, np.zeros(2 * n)) - f(x0 - dx, np.zeros(2 * n))) / (2.0 * h)
    B = np.empty((6 * n, 2 * n))
    for k in range(2 * n):
        du = np.zeros(2 * n)
        du[k] = 1.0
        B[:, k] = f(x0, du) - f(x0, np.zeros(2 * n))
    return A, B


@functools.lru_cache(maxsize=32)
def recovery_gains(A: bytes, B: bytes, n: int, delivering: int, dt: float
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(K (2n, 6n), Ad (6n, 6n), Bd (6n, 2n)) of the copy (A, B) (:func:`linearised_model`,
    given as the bytes of the float64 arrays) with only the channels of the bit mask
    ``delivering`` in B: the LQR gain of (A, B) for Q = diag(Q_LINK on q, 1), R = R_INPUT I
    (R_FAILED I with a channel off), and the ZOH discretisation of xi' = (A - B K) xi + B delta
    over ``dt`` [s]; all zero when a joint has no channel left (nothing can recover it: xi is
    dropped). Read-only and kept per (A, B, channels, dt): the Riccati equation and the matrix
    exponential are most of a law build with ``anti_windup`` (robust.yaml), and a run-time
    change of a gain builds the law again on the same copy (core/transfer.py)."""
    m = 6 * n
    on = np.array([bool(delivering >> i & 1) for i in range(2 * n)])
    if not all(on[j] or on[n + j] for j in range(n)):
        out = (np.zeros((2 * n, m)), np.zeros((m, m)), np.zeros((m, 2 * n)))
    else:
        A_ = np.frombuffer(A, dtype=float).reshape(m, m)
        B_ = np.frombuffer(B, dtype=float).reshape(m, 2 * n) * on
        Q = np.diag(np.r_[np.full(n, Q_LINK), np.ones(5 * n)])
        R = (R_INPUT if on.all() else R_FAILED) * np.eye(2 * n)
        P = scipy.linalg.solve_continuous_are(A_, B_, Q, R)
        K = np.linalg.solve(R, B_.T @ P)                            # v = K xi
        E = scipy.linalg.expm(np.block([[A_ - B_ @ K, B_],
                                        [np.zeros((2 * n, m + 2 * n))]]) * dt)
        out = (K, E[:m, :m], E[:m, m:])
    for a in out:
        a.flags.writeable = False
    return out


def command_pair(u_m) -> np.ndarray:
    """The command pair (u_1, u_2) as one array (2, ..., n)."""
    try:
        return np.array(u_m, float)
    except ValueError:          # commands of different (broadcastable) shapes
        return np.stack(np.broadcast_arrays(*u_m))


def _apply(M: np.ndarray, x: np.ndarray) -> np.ndarray:
    """M x over the last axis of x (..., k), M (m, k): the same sums in the same order for a
    batch as for one run (a BLAS product need not be), so a batch equals its single runs."""
    return (M * x[..., None, :]).sum(axis=-1)


class ModelRecoveryAntiWindup:
    """xi of the module docstring for one law; states and commands with any batch axes.

    ``model``: the model of the copy (:func:`recovery_model`); ``q0`` [rad]: the linearisation
    point (the trajectory's start); ``dt`` [s]: the sample period (xi held over it, ZOH);
    ``limit`` (2,) [N m]: the actuators' rating (> 0); ``check``: the
    :class:`.actuator_check.ActuatorCheck` of the law (which the law updates with each command
    sent), or None (every actuator taken as delivering).
    """

    def __init__(self, model, q0, dt: float, limit, check=None):
        if not np.all(np.asarray(limit, dtype=float) > 0.0):
            raise ValueError(f'anti-windup needs a command limit > 0 N m for both actuators, '
                             f'got {limit!r} N m')
        self.A, self.B = linearised_model(model, q0)
        self.n = n = model.n
        self.dt = float(dt)
        self._gains = {}        # delivering channels (a bit per channel) -> (K, Ad, Bd)
        self.K, self.Ad, self.Bd = self.gains((1 << 2 * n) - 1)
        self.rating = np.asarray(limit, dtype=float)                # (2,) [N m]
        self.limit = np.repeat(self.rating, n)                     # (2n,): u_1 then u_2
        self.xi = None          # (..., 6n) once a deficit has been seen; None: exactly 0
        self.check = check

    def gains(self, delivering: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(K (2n, 6n), Ad (6n, 6n), Bd (6n, 2n)) with only the channels of the bit mask
        ``delivering`` (bit i: channel i of u_1, u_2) in B (:func:`recovery_gains`)."""
        if delivering not in self._gains:
            self._gains[delivering] = recovery_gains(self.A.tobytes(), self.B.tobytes(),
                                                     self.n, delivering, self.dt)
        return self._gains[delivering]

    def take_state(self, other: 'ModelRecoveryAntiWindup') -> None:
        """Continue ``other``'s xi (a run-time parameter change, law.continue_from, which
        continues the actuator check)."""
        self.xi = other.xi

    def recovered(self, X: np.ndarray) -> np.ndarray:
        """x + xi for the states X (6, ..., n) (law._states' layout)."""
        if self.xi is None:
            return X
        return X + np.moveaxis(self.xi.reshape(self.xi.shape[:-1] + (6, self.n)), -2, 0)

    def command(self, out) -> None:
        """Turn the law's output ``out`` (LawOutput for the states x + xi) into the command
        sent: u = sat(u_c + K xi); advance xi by one period with the deficit of the actuators
        that deliver (``check``'s verdict before this sample's command: neither failed nor
        suspect); e_L, de_L back to the measured ones."""
        pair = command_pair(out.u_m)                                            # (2, ..., n)
        if self.xi is None:
            rating = self.rating.reshape((2,) + (1,) * (pair.ndim - 1))
            over = np.abs(pair) > rating
            suspect = None if self.check is None else self.check.suspect
            if not (over if suspect is None else over & ~suspect).any():
                if over.any():     # only suspect ones beyond the rating: clipped, no deficit
                    sent = np.minimum(np.maximum(pair, -rating), rating)
                    shape = np.shape(out.u_m[0])
                    out.u_m = tuple(sent[i].reshape(shape) for i in (0, 1))
                return             # within the limit, xi = 0: the law's output as it is
        K, Ad, Bd = self._matrices()
        u_c = np.concatenate([np.asarray(u, dtype=float) for u in out.u_m], axis=-1)  # u_1, u_2
        u = u_c if self.xi is None else u_c + _apply(K, self.xi)
        sent = np.minimum(np.maximum(u, -self.limit), self.limit)
        if self.xi is not None:          # the measured errors: x = (x + xi) - xi
            xi_q, xi_dq = self.xi[..., :self.n], self.xi[..., self.n:2 * self.n]
            out.e_L = out.e_L + xi_q
            out.de_L = out.de_L + xi_dq
        delta = u - sent
        suspect = None if self.check is None else self.check.suspect
        if suspect is not None:         # no deficit from an actuator that does not deliver
            delta = np.where(np.concatenate((suspect[0], suspect[1]), axis=-1), 0.0, delta)
        counting = np.any(delta != 0.0)
        if counting or self.xi is not None:
            xi = 0.0 if self.xi is None else _apply(Ad, self.xi)
            self.xi = xi + (_apply(Bd, delta) if counting else 0.0)
        shape = np.shape(out.u_m[0])
        out.u_m = tuple(sent[..., i * self.n:(i + 1) * self.n].reshape(shape) for i in (0, 1))

    def _matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(K, Ad, Bd) of the actuators that deliver: the full set while none has failed, else
        per run of a batch (..., 2n, 6n) etc."""
        failed = None if self.check is None else self.check.failed
        if failed is None or not np.any(failed):
            return self.K, self.Ad, self.Bd
        on = ~np.concatenate((failed[0], failed[1]), axis=-1)           # (..., 2n)
        mask = (on * (1 << np.arange(2 * self.n))).sum(axis=-1)         # (...)
        if mask.ndim == 0:
            return self.gains(int(mask))
        keys = np.unique(mask)
        table = [self.gains(int(k)) for k in keys]
        index = np.searchsorted(keys, mask)
        return tuple(np.stack([g[j] for g in table])[index] for j in range(3))
