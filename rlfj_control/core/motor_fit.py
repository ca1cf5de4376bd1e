"""Each actuator's spring stiffness relative to the model's, fitted over the start-up
(parameter ``load_split: torque``).

Why: the paper splits the link's windup demand equally, z_1 ~ z_2 (3.7), (4.1), so the torques
tau_i = K_bar_i z_i (4.2) are in proportion to the springs: "the primary and secondary
actuators will more equally share the link load if their ... flexibility constants are
similar" (Section IV). Over the +/-50 % box they need not be. With a soft actuator 1 and a stiff
actuator 2 (K_1 x0.5, K_2 x1.5) actuator 2 carries 3/4 of the load, and when it fails (the
paper's Section V scenario) actuator 1's torque has to grow 4 times while its soft spring
winds up from about 1 to 7 rad: on the heavy links of the box that drives u_m1 to the
+/-50 N m limit (docs/design.md section 4). With equal torques it grows 2 times, as on the
nominal plant. The law can set that split through the shares of :mod:`.shares` once it knows
the springs' ratio, and the start-up shows it: the rotors accelerate and the windups build up
from zero.

What: the averaged motor equation of :mod:`.actuator_check` over each sample period,

    u_i - T_mi = J_i a_i + B_i b_i + Gamma_i K_bar_i zbar_i                         (2.2)-(2.3)

(a_i the rotor's mean acceleration over the period, b_i and zbar_i the means of its rate and
windup (3.5)), is fitted by least squares for J_i, B_i and Gamma_i K_bar_i over the samples of
``window_s`` from the first: a 3 x 3 normal equation per actuator, accumulated sample by
sample (its columns scaled to unit diagonal). T_mi (5.3), bounded by T_m_bound, is the fit's
noise, with the trapezoid averages (the check's MARGIN_NM): each period's equation is off by at
most W = T_m_bound + MARGIN_NM. That bounds the fit's error, for any such noise: with Phi the
k rows of the window and N = Phi^T Phi,

    |theta_hat_j - theta_j| = |e_j^T N^-1 Phi^T w| <= sqrt((N^-1)_jj) ||w||_2
                            <= sqrt((N^-1)_jj) W sqrt(k)                      (Cauchy-Schwarz)

(the bound, for Gamma_i K_bar_i). An actuator's fit is taken at the end of the window where its
bound is within the box (u_K K_bar_hat_i: the fit says more than the box does); where it is not
yet (or the fit is singular: no motion), the window goes on until it is, solved every CHECK_S,
for at most MAX_WINDOWS windows. It is not taken where the actuator check took the actuator as
failed within the window, or at the last window. Over robust.yaml's start-up the bound is
1-32 % of the fitted spring on check_issue3's 276 plants, every error at most 0.25 of it, and
every fit is taken at the window's end. A window of steady tracking excites the rotors less
(the rotor's acceleration and its windup move nearly in proportion): on random#00, the fit of a
run-time switch at 2 s is 19 and 29 % off at 1.3 s, with bounds of 126 and 213 % of the fitted
springs, and is taken once the longer window has narrowed it (test_motor_fit.py).
:meth:`MotorFit.kappa` gives K_bar_i / K_bar_hat_i, clipped to the box's range of K_i
(1 +/- u_K), for the joints whose actuators are both taken, and 1 for the others;
:meth:`MotorFit.not_taken` says why. The fit is of the plant, so a law built on a run-time
change of the model takes it over as it is (:meth:`MotorFit.take_state`).
"""
from __future__ import annotations

import numpy as np

from .actuator_check import MARGIN_NM, MAX_PERIOD_S

#: smallest determinant of the normal matrix scaled to unit diagonal (so within [0, 1]) at which
#: the fit is taken: near 0 its columns (rotor acceleration, rate, windup) are near collinear
DET_MIN = 1e-12
#: why :meth:`MotorFit.kappa` leaves an actuator's joint at kappa = 1 (:meth:`MotorFit.not_taken`;
#: read after "actuator i")
NOT_TAKEN = {1: 'failed within the window', 2: 'did not move (a singular fit)',
             3: 'has an error bound wider than the box'}
#: how many windows the fit goes on for at most while a bound is wider than the box
MAX_WINDOWS = 10
#: how often the fit is solved while its window goes on [s]: solved at every sample, it added
#: about 110 us to the law's step (p50 259 against 150 us in the window, random#00's switch)
CHECK_S = 0.01
_OPEN = -1              # an actuator's verdict while its fit goes on


class MotorFit:
    """The fit of the module docstring for one law; states of any batch shape.

    ``model``: the law's nominal model (its gear ratios Gamma_i give the windups, its
    K_bar_hat_i the scale of the box); ``window_s`` [s] (> 0): how long after the first sample
    the fit takes samples at least; ``T_m_bound`` [N m]: the bound on the motor disturbances
    (the fit's noise, with MARGIN_NM); ``K_rel`` (2,): the box's relative range u_K of K_1,
    K_2.
    """

    def __init__(self, model, window_s: float, T_m_bound: float, K_rel):
        if not window_s > 0.0:
            raise ValueError(f'the fit window must be > 0 s, got {window_s!r}')
        acts = (model.act1, model.act2)
        gamma = np.stack([np.asarray(a.gamma, float) for a in acts])
        self._inv_gamma = 1.0 / gamma[:, None]                        # (2, 1, n)
        self._GK = np.stack([np.asarray(a.gamma * a.K_bar, float) for a in acts])[:, None]
        self._u = np.asarray(K_rel, float).reshape(2, 1, 1)
        self.window_s = float(window_s)
        self._noise = float(T_m_bound) + MARGIN_NM   # W: each period's equation error [N m]
        self.t0 = None          # the first sample [s]
        self._prev = None       # (t, X (6, B, n), sent (2, B, n)) of the last sample
        self._N = None          # (2, B, n, 3, 3): the normal matrix, summed over the samples
        self._r = None          # (2, B, n, 3): the right-hand side
        self._periods = 0       # k: the sample periods taken
        self._shape = None      # the batch shape (2, ..., n) of the commands
        self.why = None         # (2, B, n) int: _OPEN while the fit goes on, then 0 (taken) or
        #                         a key of NOT_TAKEN
        self.stiffness = None   # (2, B, n): Gamma_i K_bar_i fitted, where decided (else nan)
        self.bound = None       # (2, B, n): the bound on its error [N m / rad] (module doc)
        self.decided_at = None  # (2, B, n): when each verdict came [s] (nan while open)
        self.done = False       # every verdict in
        self._solved_at = -np.inf  # the last sample the fit was solved at [s]

    def take_state(self, other: 'MotorFit') -> None:
        """Continue ``other``'s fit (a run-time parameter change, law.continue_from). Its arrays
        are copied: the law it replaces steps once more for the fade (core/transfer.py), and adds
        that period to its own."""
        copy = (lambda a: None if a is None else a.copy())
        self.t0, self._prev, self._shape = other.t0, other._prev, other._shape
        self._N, self._r, self._periods = copy(other._N), copy(other._r), other._periods
        self.why, self.stiffness, self.bound = copy(other.why), copy(other.stiffness), \
            copy(other.bound)
        self.decided_at, self.done = copy(other.decided_at), other.done
        self._solved_at = other._solved_at

    def resend(self, sent: np.ndarray) -> None:
        """The command actually sent at the last sample (as ActuatorCheck.resend)."""
        if self._prev is not None and not self.done:
            self._prev = self._prev[:2] + (np.asarray(sent, float).reshape(self._prev[2].shape),)

    def update(self, t: float, X: np.ndarray, sent: np.ndarray,
               failed: np.ndarray | None) -> bool:
        """Take the period that ends at the sample (t, X) (the measured states (6, ..., n)),
        then keep ``sent`` (2, ..., n), the command held over the next one; ``failed`` (2, ...,
        n) or None: the actuator check's verdict. Returns whether a verdict came at this
        sample."""
        if self.done:
            return False
        self._shape, n = np.shape(sent), X.shape[-1]
        X = np.asarray(X, float).reshape(6, -1, n)
        prev, self._prev = self._prev, (t, X, np.asarray(sent, float).reshape(2, -1, n))
        if self.t0 is None:
            self.t0 = t
            shape = (2,) + X.shape[1:]
            self._N, self._r = np.zeros(shape + (3, 3)), np.zeros(shape + (3,))
            self.why = np.full(shape, _OPEN)
            self.stiffness, self.bound = np.full(shape, np.nan), np.full(shape, np.nan)
            self.decided_at = np.full(shape, np.nan)
        if prev is not None and 0.0 < t - prev[0] <= MAX_PERIOD_S:
            self._take(prev[1], X, prev[2], 1.0 / (t - prev[0]))
            self._periods += 1
        elapsed = t - self.t0
        last = elapsed >= MAX_WINDOWS * self.window_s
        solved = elapsed >= self.window_s and (t - self._solved_at >= CHECK_S or last)
        failing = failed is not None and np.any(failed)
        if not (solved or failing):       # no verdict can come: the window's samples stay cheap
            return False
        open_ = self.why == _OPEN
        verdict = np.full(open_.shape, _OPEN)
        if failing:
            verdict = np.where(np.asarray(failed, bool).reshape(open_.shape), 1, verdict)
        if solved:
            self._solved_at = t
            stiffness, bound, ok = self._solve()
            narrow = ok & (bound <= self._u * self._GK)
            verdict = np.where(verdict == _OPEN, np.where(narrow, 0, _OPEN), verdict)
            if last:
                verdict = np.where(verdict == _OPEN, np.where(ok, 3, 2), verdict)
        new = open_ & (verdict != _OPEN)
        if solved:
            self.stiffness = np.where(new & (verdict == 0), stiffness, self.stiffness)
            self.bound = np.where(new, bound, self.bound)
        self.why = np.where(new, verdict, self.why)
        self.decided_at = np.where(new, t, self.decided_at)
        self.done = not (self.why == _OPEN).any()
        return bool(new.any())

    def _take(self, X1: np.ndarray, X: np.ndarray, u: np.ndarray, inv_dt: float) -> None:
        w, w1 = X[3::2], X1[3::2]                                    # rotor rates (2, B, n)
        z = X[2::2] - X[0][None] * self._inv_gamma                   # windups (3.5)
        z1 = X1[2::2] - X1[0][None] * self._inv_gamma
        phi = np.stack(((w - w1) * inv_dt, 0.5 * (w + w1), 0.5 * (z + z1)), axis=-1)  # (2, B, n, 3)
        self._N += phi[..., :, None] * phi[..., None, :]
        self._r += phi * u[..., None]

    def _solve(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(Gamma_i K_bar_i (2, B, n) from the normal equations, the bound on its error, and
        where the fit is not singular)."""
        N, r = self._N, self._r
        d = np.einsum('...ii->...i', N)
        scale = np.where(d > 0.0, np.sqrt(d), 1.0)                   # unit diagonal
        Ns = N / (scale[..., :, None] * scale[..., None, :])
        ok = np.linalg.det(Ns) > DET_MIN   # an LU, not cond's SVD (its first call ~20 ms)
        Ns = np.where(ok[..., None, None], Ns, np.eye(3))
        e_K = np.zeros_like(r)
        e_K[..., 2] = 1.0
        sol = np.linalg.solve(Ns, np.stack((r / scale, e_K), axis=-1))  # theta, (Ns^-1) e_K
        bound = (np.sqrt(np.maximum(sol[..., 2, 1], 0.0)) / scale[..., 2]
                 * self._noise * np.sqrt(self._periods))         # sqrt((N^-1)_22) W sqrt(k)
        return sol[..., 2, 0] / scale[..., 2], bound, ok

    def not_taken(self) -> np.ndarray:
        """(2, ..., n) int: 0 where an actuator's fit is taken, _OPEN (-1) while it goes on, else
        the key of its reason in :data:`NOT_TAKEN`."""
        return self.why.reshape(self._shape)

    def decided(self) -> np.ndarray:
        """(..., n) bool: the joints whose actuators both have their verdict."""
        open_ = self.not_taken() == _OPEN
        return ~(open_[0] | open_[1])

    def relative(self) -> tuple[np.ndarray, np.ndarray]:
        """(the fitted K_bar_i / K_bar_hat_i, unclipped, and its error bound, each (2, ..., n);
        nan where not decided)."""
        return ((self.stiffness / self._GK).reshape(self._shape),
                (self.bound / self._GK).reshape(self._shape))

    def kappa(self) -> np.ndarray:
        """K_bar_i / K_bar_hat_i (2, ..., n) of the fit, each within 1 +/- u_K (the box's range
        of K_1, K_2), for the joints whose actuators are both taken; 1 elsewhere."""
        kappa = np.clip(self.stiffness / self._GK, 1.0 - self._u, 1.0 + self._u)
        taken = self.not_taken() == 0
        return np.where((taken[0] & taken[1])[None], kappa.reshape(self._shape), 1.0)
