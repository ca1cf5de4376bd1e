"""The actuators' shares of u_L in (3.7), moved to the ones left when one fails (parameter
``failure_share_s``), and set for equal torques or equal travel from the fitted springs
(``load_split: torque``, ``travel``).

The paper splits the link's windup demand equally: eta_i = 1/2 u_L - z_i (3.7), so that each
actuator "is providing approximately its share of the desired control torque" (3.6). With
shares s_i this is

    eta_i = 1/2 s_i u_L - z_i,        s_1 = s_2 = 1 in the paper,

and (3.6) becomes M r_L' = ... + w_L - 1/2 (s_1 K_bar_1 + s_2 K_bar_2) u_L + sum_i K_bar_i eta_i:
the link gets the torque (3.15) designed for, 1/2 K_bar_T u_L, as long as
sum_i s_i K_bar_i = K_bar_T over the actuators that deliver.

Why: when actuator 2 fails (the paper's Section V scenario) its windup no longer follows its
target, and with s = (1, 1) the link loop gets half its torque per unit of u_L. The corrected
mode's link observer (law.ModelDerivativeLaw) is incremental: it adds to the torque the model
sees in the measured windups, K_bar_hat_1 z_1 + K_bar_hat_2 z_2; with z_1 = u_L / 2 and z_2
not following, that sum is u_L / 2 per u_L, and the observer's integral action turns into a
leak. Only the link integral k_I_L then carries the lost share, slowly (robust.yaml on the
nominal plant: 1.1e-2 rad over [4, 10] s). Once :class:`.actuator_check.ActuatorCheck` finds
actuator k not delivering, the others' shares become

    s_i = K_bar_hat_T / sum_{j delivering} K_bar_hat_j     (2 for the one left of two equal ones),

and the failed one keeps s_k = 1 (its loop keeps commanding, so that the check sees it deliver
again after a restore, when every share returns to 1). Each change moves the shares along a
quintic over ``failure_share_s`` (zero rate and curvature at both ends): the windup target
1/2 s_i u_L is then smooth, and its rate and curvature enter u_eta_i (3.15) through the
derivative stencils of the law's kernel (law_kernel.step). A step in s_i would ask the rotor for
a step in windup, a command far beyond the limit.

Equal torques (``load_split: torque``): with s_i = 1 the torques tau_i = K_bar_i z_i (4.2) are
in proportion to the springs (Section IV). Given kappa_i = K_bar_i / K_bar_hat_i (fitted over
the start-up, :mod:`.motor_fit`), the shares

    s_i = K_bar_hat_T / (kappa_i K_bar_hat_i sum_j 1 / kappa_j)              (balanced_shares)

give kappa_i K_bar_hat_i s_i, the plant's torque per unit of 1/2 u_L, equal for both, and keep
sum_i s_i K_bar_hat_i = K_bar_hat_T, the model's torque per unit of u_L that the corrected
mode's incremental observer needs (with any other sum the windup loop z_i -> 1/2 s_i u_L feeds
the measured windups back with a gain other than 1: failover shares made from the plant's
springs, K_bar_T / K_bar_1 = 4 for a soft actuator 1 left, lost the link in scratch runs). They
are the base the schedule returns to when no actuator of a joint is failed; a failure moves to
the failover shares as above.

Equal travel (``load_split: travel``): when actuator k fails, the one left, i, has to add the
failed one's torque tau_k, a windup step tau_k / K_bar_i, and the failed rotor, let go, gives
the link tau_k back as an oscillation through its spring. Equal torques make that step
tau_T / (2 K_bar_i), longer for a soft actuator left than for a stiff one by the ratio of the
springs. Torques in inverse proportion to the springs, K_bar_1 tau_1 = K_bar_2 tau_2, make it
tau_T / (K_bar_1 + K_bar_2) whichever actuator fails, and give the stiff actuator, whose
failure a soft one would find the harder to take over, the smaller torque. The shares

    s_i = K_bar_hat_T / (kappa_i K_bar_hat_i)^2 / sum_j 1 / (kappa_j^2 K_bar_hat_j)

give kappa_i K_bar_hat_i s_i in inverse proportion to kappa_i K_bar_hat_i and keep
sum_i s_i K_bar_hat_i = K_bar_hat_T as above; equal springs give 1 for either split
(docs/design.md section 4, "Equal travel").
"""
from __future__ import annotations

import numpy as np


def failover_shares(kbar_hat: np.ndarray, failed: np.ndarray,
                    base: np.ndarray | None = None) -> np.ndarray:
    """The shares s_i (2, ..., n) for the actuators ``failed`` (2, ..., n) bool: K_bar_hat_T /
    sum of K_bar_hat_j over the delivering ones for each delivering actuator, 1 for a failed one
    and for every actuator of a joint with none left; ``base`` (2, ..., n) or None (1) for the
    actuators of a joint with none failed. ``kbar_hat`` (2, n): K_bar_hat_i (2.10)."""
    failed = np.asarray(failed, bool)
    K = np.asarray(kbar_hat, float).reshape((2,) + (1,) * (failed.ndim - 2) + (-1,))
    on = ~failed
    delivering = (K * on).sum(axis=0)
    left = delivering > 0.0
    s = np.where(on & left, (K[0] + K[1]) / np.where(left, delivering, 1.0), 1.0)
    return s if base is None else np.where(failed.any(axis=0), s, base)


#: What each ``load_split`` shares equally, for logs and reports (the paper's is (3.7)).
SPLITS = {'windup': 'equal windups (3.7)', 'torque': 'equal torques', 'travel': 'equal travel'}


def balanced_shares(kbar_hat: np.ndarray, kappa: np.ndarray, split: str = 'torque'
                    ) -> np.ndarray:
    """The shares s_i (2, ..., n) of equal torques (``split`` 'torque') or of equal travel
    ('travel', torques in inverse proportion to the springs; module docstring) for the springs
    ``kappa`` (2, ..., n) = K_bar_i / K_bar_hat_i; ``kbar_hat`` (2, n): K_bar_hat_i (2.10).
    kappa = 1 gives s_i = K_bar_hat_T / (2 K_bar_hat_i) for 'torque': 1 for equal model
    springs, for either split. ValueError for any other split ('windup' has no shares to set:
    s_i = 1)."""
    if split not in ('torque', 'travel'):
        raise ValueError(f"balanced_shares: split must be 'torque' or 'travel', got {split!r}")
    kappa = np.asarray(kappa, float)
    K = np.asarray(kbar_hat, float).reshape((2,) + (1,) * (kappa.ndim - 2) + (-1,))
    if split == 'torque':
        return (K[0] + K[1]) / (kappa * K * (1.0 / kappa).sum(axis=0))
    Kt = kappa * K
    return (K[0] + K[1]) / (Kt * Kt * (1.0 / (kappa * Kt)).sum(axis=0))


def quintic(s: np.ndarray, duration: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """p(s) = 10 s^3 - 15 s^4 + 6 s^5 on s in [0, 1] (clipped outside), and its first and second
    derivatives in time for s = (t - t_0) / duration [1/s, 1/s^2] (duration [s]: a float or an
    array that broadcasts with s)."""
    s = np.minimum(np.maximum(s, 0.0), 1.0)        # np.clip, faster on small arrays
    s2, c = s * s, 1.0 - s
    p = s2 * s * (10.0 - 15.0 * s + 6.0 * s2)
    dp = 30.0 * s2 * (c * c) / duration
    ddp = 60.0 * s * c * (1.0 - 2.0 * s) / (duration * duration)
    return p, dp, ddp


class ShareSchedule:
    """The shares s_i of (3.7) over time, for one law (states with any batch axes).

    ``kbar_hat`` (2, n): the model's K_bar_hat_i; ``duration`` [s] (> 0): the time a change of
    shares takes. Until an actuator is found failed or a base is set (:meth:`set_base`) every
    share is exactly 1 (``ramp`` None), and the law's arithmetic is the paper's split bit for
    bit.
    """

    def __init__(self, kbar_hat: np.ndarray, duration: float):
        if not duration > 0.0:
            raise ValueError(f'failure_share_s must be > 0 s, got {duration!r}')
        self.kbar_hat = np.asarray(kbar_hat, float)
        self.duration = float(duration)
        self.ramp = None    # (from, to, t_0, duration) (2, ..., n) each once a share has
        #                     changed (a ramp keeps the duration [s] it started with)
        self.base = None    # (2, ..., n): the shares of a joint with none failed, or None (1)
        self._failed = None  # the check's verdict the shares were last set for (a copy)
        self._end = np.inf  # when every ramp has ended [s]
        self._rows = None   # (batch shape, kernel_rows) once every ramp has ended

    def set_base(self, base: np.ndarray) -> None:
        """The shares ``base`` (2, ..., n) for the joints with no actuator failed from the next
        :meth:`retarget` on (moved to over ``duration`` like a failure's)."""
        self.base = np.asarray(base, float)
        self._failed = None

    def retarget(self, t: float, failed: np.ndarray) -> None:
        """After the sample at t [s]: move toward the shares of the actuators ``failed``
        (2, ..., n); a share whose target changes starts a new ramp from its value at t."""
        if self._failed is not None and np.array_equal(failed, self._failed):
            return                          # the same verdict as at the last sample
        self._failed = np.array(failed, bool)
        target = failover_shares(self.kbar_hat, failed, self.base)
        if self.ramp is None:
            if np.all(target == 1.0):
                return
            ones = np.ones_like(target)
            self._start_ramp((ones, target, np.full(target.shape, float(t)),
                              np.full(target.shape, self.duration)))
            return
        start, end, t_0, duration = self.ramp
        moved = target != end
        if moved.any():
            now = self.at(t)[0]
            self._start_ramp((np.where(moved, now, start), target,
                              np.where(moved, float(t), t_0),
                              np.where(moved, self.duration, duration)))

    def _start_ramp(self, ramp: tuple) -> None:
        self.ramp = ramp
        self._end = float(np.max(ramp[2] + ramp[3]))
        self._rows = None

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(s_i, ds_i/dt, d2s_i/dt2) at t [s], each (2, ..., n); requires ``ramp``."""
        start, end, t_0, duration = self.ramp
        p, dp, ddp = quintic((t - t_0) / duration, duration)
        d = end - start
        return start + d * p, d * dp, d * ddp

    def kernel_rows(self, t: float, shape: tuple, n: int) -> np.ndarray:
        """:meth:`at` as law_kernel.step takes it, (B, 6, n) for the batch ``shape``: s_1, s_2,
        their rates, their curvatures. Made once when every ramp has ended (the shares are
        constant from then on: a step of the law costs what it did before the failure)."""
        if self._rows is not None and self._rows[0] == shape:
            return self._rows[1]
        if shape == ():                                   # one run: (2, n) each
            rows = np.empty((1, 6, n))
            rows[0, 0:2], rows[0, 2:4], rows[0, 4:6] = self.at(t)
        else:
            rows = np.concatenate([np.moveaxis(np.broadcast_to(x, (2,) + shape + (n,)), 0, -2)
                                   for x in self.at(t)], axis=-2).reshape((-1, 6, n))
        if t >= self._end:
            self._rows = (shape, rows)
        return rows

    def take_state(self, other: 'ShareSchedule') -> None:
        """Continue ``other``'s ramp (a run-time parameter change, law.continue_from); the base
        is the new law's to set (its model's K_bar_hat may differ)."""
        self.ramp, self._failed = other.ramp, None
        self._end, self._rows = other._end, None
