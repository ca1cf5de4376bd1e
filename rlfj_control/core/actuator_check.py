"""Is each actuator delivering the torque it is sent? A set-membership test of (2.2)-(2.3).

Why: the model-recovery anti-windup (:mod:`.anti_windup`) counts the torque the command limit
takes away. An actuator that fails unnoticed (the paper's scenario: actuator 2 at 3 s) leaves
its loop commanding up to the limit while its rotor gets nothing; counted as a deficit, that
command would be taken for torque the link had got. The anti-windup needs to know which
actuators deliver, without the controller being told (the paper's law is not), and so do the
shares of u_L (:mod:`.shares`), which move a failed actuator's share to the others. The law
runs one check for both (parameter anti_windup or failure_share_s) and updates it with every
command it sends.

What: over each sample period [t_1, t] the command u_i sent at t_1 is held. A working actuator i
of a plant in the uncertainty box satisfies (2.2)/(2.3) averaged over the period,

    u_i - T_mi = J_i a_i + B_i b_i + Gamma_i tau_i,
    a_i = (dq_mi(t) - dq_mi(t_1)) / (t - t_1),  b_i = (dq_mi(t) + dq_mi(t_1)) / 2,
    tau_i = (tau_i(t) + tau_i(t_1)) / 2    (tau_i = K_bar_i z_i, (4.2)),

for some J_i, B_i, K_i within +/-u_k of nominal and |T_mi| <= T_m_bound. With the nominal
terms A = J_hat a, Bt = B_hat b, C = Gamma tau_hat (tau_hat of the nominal K) that is

    |u_i - (A + Bt + C)| <= u_J |A| + u_B |Bt| + u_K |C| + T_m_bound + margin.

The margin covers the trapezoid averages (MARGIN_NM + MARGIN_REL (|A| + |Bt| + |C|)). An
actuator that breaks this rule for ``hold_s`` without a break is taken as failed: no plant of
the box could have answered its command so. The same test with u_i = 0, broken for ``hold_s``,
says that the rotor is driven, and a failed actuator whose rotor is driven again counts as
delivering again (an actuator restored). The test never uses the law's own gains; a failed
actuator whose command stays within the spread its rotor's free motion allows is not seen (it
then also has no deficit to confuse).
"""
from __future__ import annotations

import numpy as np

from . import law_kernel as kernel
from .bounds import Box

#: the margin of the averaged motor equation: N m, and relative to the sum of its terms. The
#: largest excess of a working actuator over the rule without it, on check_issue3's 276 plants
#: with robust.yaml (both actuators, and actuator 1 of the failure runs): 2.5e-5 N m, the
#: trapezoid averages (docs/design.md section 4). Sensor noise on a robot adds to it: the
#: differenced rotor velocity is the term to watch.
MARGIN_NM = 0.05
MARGIN_REL = 0.02
#: how long the rule must be broken [s] before an actuator counts as failed
HOLD_S = 0.02
#: a longer period between samples [s] (a pause of the state stream, a watchdog's zero torque in
#: between) is not tested: what was applied over it is not known
MAX_PERIOD_S = 0.01


class ActuatorCheck:
    """The test of the module docstring for one law; states of any batch shape.

    ``model``: the law's nominal model; ``box``: the uncertainty box (J_i, B_i, K_i used);
    ``T_m_bound`` [N m]: the bound on the motor disturbances; ``hold_s`` [s]: how long the rule
    must be broken before an actuator counts as failed.
    """

    def __init__(self, model, box: Box, T_m_bound: float, hold_s: float = HOLD_S):
        acts = (model.act1, model.act2)
        rel = np.array([[box.rel(f'{p}{i}_{u}') for i in (1, 2)] for p, u in
                        (('J', 'kgm2'), ('B', 'Nms_per_rad'), ('K', 'Nm_per_rad'))])  # (3, 2)
        per = [np.stack([np.asarray(getattr(a, k), float) for a in acts])
               for k in ('J', 'B', 'gamma', 'K_bar')]                             # each (2, n)
        # kernel.actuator_rule's coef (8, 2, n): J_hat, B_hat, Gamma, K_bar_hat, 1 / Gamma, and
        # the weights u_k + MARGIN_REL of |A|, |Bt|, |C|
        weights = (rel + MARGIN_REL)[..., None] * np.ones_like(per[0])
        self._coef = np.ascontiguousarray(np.concatenate(
            [np.stack(per), 1.0 / per[2][None], weights]))
        self._spread0 = float(T_m_bound) + MARGIN_NM
        self.hold_s = float(hold_s)
        self._prev = None       # (t, X (6, B, n), sent (2, B, n)) of the last sample
        self._since = None      # (2, ..., n): when the rule was last kept [s]
        self._idle_since = None  # (2, ..., n): when 'no torque' last explained the rotor [s]
        self._broken = None     # (2, B, n) bool: the last period's verdicts (kernel output)
        self._driven = None
        self.failed = None      # (2, ..., n) bool once a sample period has been tested
        self.failed_at = None   # (2, ..., n) [s]: when it counted as failed (nan: it did not)

    @property
    def suspect(self) -> np.ndarray | None:
        """(2, ..., n) bool: failed, or breaking the rule over the last period tested (not yet
        for hold_s); None until a period has been tested (by this check or by the one it
        continues, :meth:`take_state`)."""
        if self.failed is None or self._broken is None:
            return self.failed
        return self.failed | self._broken.reshape(self.failed.shape)

    def take_state(self, other: 'ActuatorCheck') -> None:
        """Continue ``other``'s test (a run-time parameter change, law.continue_from): what it
        found failed stays failed."""
        self._prev, self._since, self._idle_since = other._prev, other._since, other._idle_since
        self.failed, self.failed_at = other.failed, other.failed_at

    def resend(self, sent: np.ndarray) -> None:
        """The command actually sent at the last sample, if it is not the one :meth:`update`
        was given (the node's bumpless fade after a parameter change, a zero command in place
        of a non-finite one)."""
        if self._prev is not None:
            self._prev = self._prev[:2] + (_flat(sent, self._prev[1].shape[-1]),)

    def found(self) -> list[tuple[int, int, float]]:
        """(actuator 1 or 2, joint index, t [s] when it counted as failed) of every actuator
        taken as failed, for a single run (states (6, n))."""
        if self.failed is None:
            return []
        return [(i + 1, j, float(self.failed_at[i, j])) for i, j in zip(*np.nonzero(self.failed))]

    def update(self, t: float, X: np.ndarray, sent: np.ndarray) -> np.ndarray | None:
        """Test the period that ends at the sample (t, X) (the measured states, (6, ..., n)),
        then keep ``sent`` (2, ..., n), the command held over the next period. Returns
        ``failed`` (None until a period has been tested)."""
        n = X.shape[-1]
        prev, self._prev = self._prev, (t, _flat(X, n), _flat(sent, n))
        if prev is None or not t > prev[0]:
            return self.failed
        t1, X1, u = prev
        if t - t1 > MAX_PERIOD_S:
            if self._since is not None:
                self._since = np.full(self._since.shape, t)
                self._idle_since = np.full(self._since.shape, t)
            return self.failed
        if self._broken is None:
            self._broken = np.zeros(u.shape, np.bool_)
            self._driven = np.zeros(u.shape, np.bool_)
        shape = sent.shape
        found = kernel.actuator_rule(self._prev[1], X1, u, 1.0 / (t - t1), self._coef,
                                     self._spread0, self._broken, self._driven)
        if self.failed is None:
            self.failed = np.zeros(shape, bool)
            self.failed_at = np.full(shape, np.nan)
            self._since = np.full(shape, t1)
            self._idle_since = np.full(shape, t1)
        self._since, held = self._held(found & 1, self._broken, self._since, t, shape)
        if held is not None and (new := held & ~self.failed).any():   # the rule broken: failed
            self.failed_at = np.where(new, t, self.failed_at)
            self.failed = self.failed | new
        self._idle_since, held = self._held(found & 2, self._driven, self._idle_since, t, shape)
        if held is not None and (back := held & self.failed).any():   # 'no torque' broken too
            self.failed = self.failed & ~back                         # restored
            self.failed_at = np.where(back, np.nan, self.failed_at)
        return self.failed

    def _held(self, any_flag: int, flags: np.ndarray, since: np.ndarray, t: float,
              shape: tuple) -> tuple[np.ndarray, np.ndarray]:
        """(when each of ``flags`` (kernel output) was last false, whether it has now been true
        for hold_s, or None when none is true); ``any_flag``: the kernel said some is true."""
        if not any_flag:
            since.fill(t)
            return since, None
        flags = flags.reshape(shape)
        since = np.where(flags, since, t)
        return since, flags & (t - since >= self.hold_s)


def _flat(a: np.ndarray, n: int) -> np.ndarray:
    """(k, ..., n) as the kernel's contiguous (k, B, n)."""
    a = np.asarray(a, float)
    return np.ascontiguousarray(a.reshape(a.shape[0], -1, n))
