"""Model-recovery anti-windup at the command limit (parameter ``anti_windup_s``).

Why: the law (3.15) is a high-gain cascade that assumes its command reaches the actuator. In the
start-up of a heavy plant of the +/-50 % box the command exceeds the actuators' rating; the
clipped torque leaves the link behind the law's plan, the errors of every level grow and the
cascade's commands run away (docs/design.md section 4: robust.yaml's 39 diverging plants all
diverge through the limit, none without it).

What (model recovery anti-windup, Zaccarian & Teel, "Modern Anti-windup Synthesis", 2011,
ch. 3): a copy of the nominal model (2.1)-(2.3), linearised about the start of the trajectory,
is driven by the torque the limit took away,

    xi' = (A - B K) xi + B delta,   delta = u_c + v - sat(u_c + v),   v = K xi,

with u_c the law's command, v = K xi added to it and K an LQR gain of (A, B). xi is the part of
the state the missing torque would have made: the law is fed x + xi, the state of the model
plant that got every N m it asked for, so its errors and integral do not wind up; as xi returns
to 0 through v, the plant is steered onto that state. Without saturation delta = 0, xi stays 0
and the law's output is the plain law's, bit for bit. e_L and de_L in the output are the
measured ones (x, not x + xi); the law's internal signals (r_L, eta_i, Pi_i) are those of x + xi.

The deficit is counted for ``window_s`` seconds after the law's start (its start-up, where the
limit binds), then xi decays on its own: an actuator that fails unnoticed (the paper's
scenario, 3 s) leaves its loop commanding up to the limit, and a deficit model would take that
for torque the link had got (measured: with the window open for the whole run the failure runs
lose 0.2-1.4 rad on the 49 plants robust.yaml fails, docs/design.md).
"""
from __future__ import annotations

import numpy as np
import scipy.linalg

#: LQR weights of K: Q = diag(Q_LINK on q, 1 on the other five blocks), R = R_INPUT I. Chosen on
#: the 49 plants of check_issue3 that robust.yaml fails with a 2 s window (plants beyond 5 rad:
#: R_INPUT 1e-3: 34, 1e-2: 24, 1e-1: 25, 1: 24; scratch runs, docs/design.md section 4).
Q_LINK = 100.0
R_INPUT = 1e-2
#: the finite-difference step of the linearisation of (2.1)-(2.3) [state units]
LINEARISE_STEP = 1e-6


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


def _apply(M: np.ndarray, x: np.ndarray) -> np.ndarray:
    """M x over the last axis of x (..., k), M (m, k): the same sums in the same order for a
    batch as for one run (a BLAS product need not be), so a batch equals its single runs."""
    return (M * x[..., None, :]).sum(axis=-1)


class ModelRecoveryAntiWindup:
    """xi of the module docstring for one law; states and commands with any batch axes.

    ``model``: the law's nominal model; ``q0`` [rad]: the linearisation point (the trajectory's
    start); ``dt`` [s]: the sample period (xi held over it, ZOH); ``limit`` (2,) [N m]: the
    actuators' rating (> 0); ``window_s`` [s]: deficits counted for t - t0 < window_s.
    """

    def __init__(self, model, q0, dt: float, limit, window_s: float):
        if not (window_s > 0.0 and np.all(np.asarray(limit, dtype=float) > 0.0)):
            raise ValueError(f'anti-windup needs a window > 0 s and a command limit > 0 N m for '
                             f'both actuators, got {window_s!r} s and {limit!r} N m')
        A, B = linearised_model(model, q0)
        n = model.n
        Q = np.diag(np.r_[np.full(n, Q_LINK), np.ones(5 * n)])
        R = R_INPUT * np.eye(2 * n)
        P = scipy.linalg.solve_continuous_are(A, B, Q, R)
        self.K = np.linalg.solve(R, B.T @ P)                     # v = K xi, (2n, 6n)
        m = 6 * n
        E = scipy.linalg.expm(np.block([[A - B @ self.K, B], [np.zeros((2 * n, m + 2 * n))]])
                              * dt)
        self.Ad, self.Bd = E[:m, :m], E[:m, m:]
        self.n = n
        self.rating = np.asarray(limit, dtype=float)                # (2,) [N m]
        self.limit = np.repeat(self.rating, n)                     # (2n,): u_1 then u_2
        self.window_s = float(window_s)
        self.xi = None          # (..., 6n) once a deficit has been seen; None: exactly 0

    def take_state(self, other: 'ModelRecoveryAntiWindup') -> None:
        """Continue ``other``'s xi (a run-time parameter change, law.continue_from)."""
        self.xi = other.xi

    def recovered(self, X: np.ndarray) -> np.ndarray:
        """x + xi for the states X (6, ..., n) (law._states' layout)."""
        if self.xi is None:
            return X
        return X + np.moveaxis(self.xi.reshape(self.xi.shape[:-1] + (6, self.n)), -2, 0)

    def command(self, since_start: float, out) -> None:
        """Turn the law's output ``out`` (LawOutput for the states x + xi) into the command
        sent: u = sat(u_c + K xi); advance xi by one period with the deficit; e_L, de_L back to
        the measured ones. ``since_start`` [s]: t - t0 of the law's run."""
        if self.xi is None and not any(np.any(np.abs(u) > lim) for u, lim in
                                       zip(out.u_m, self.rating)):
            return                      # within the limit, xi = 0: the law's output as it is
        u_c = np.concatenate([np.asarray(u, dtype=float) for u in out.u_m], axis=-1)  # u_1, u_2
        u = u_c if self.xi is None else u_c + _apply(self.K, self.xi)
        sent = np.minimum(np.maximum(u, -self.limit), self.limit)
        if self.xi is not None:          # the measured errors: x = (x + xi) - xi
            xi_q, xi_dq = self.xi[..., :self.n], self.xi[..., self.n:2 * self.n]
            out.e_L = out.e_L + xi_q
            out.de_L = out.de_L + xi_dq
        delta = u - sent
        counting = since_start < self.window_s and np.any(delta != 0.0)
        if counting or self.xi is not None:
            xi = 0.0 if self.xi is None else _apply(self.Ad, self.xi)
            self.xi = xi + (_apply(self.Bd, delta) if counting else 0.0)
        shape = np.shape(out.u_m[0])
        out.u_m = tuple(sent[..., i * self.n:(i + 1) * self.n].reshape(shape) for i in (0, 1))
