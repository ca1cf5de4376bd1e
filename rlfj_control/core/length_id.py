"""The link length from the first fall, and the start-up plans by length (``identify_link_length``).

Why: over the +/-50 % box the plants that miss the robustness figures are mostly the heaviest
links, and the start-up plan (:mod:`.startup`) and the model were made for the nominal one
(docs/design.md section 4). One parameter of those links is measured at the start for free: the
plant starts at zero windup, so until the windup builds up the link falls under gravity alone,

    m L^2 ddq = -m g L f(q) + K_bar_T z + T_L,   z ~ 0   =>   ddq = -(g / L) f(q)    (2.1), (3.42)

(f = sin or cos, the gravity convention of the single link; the mass cancels). The law of
derivative mode 'corrected' measures ddq at its second sample (the backward difference of the
link velocity it already takes for its residual) and plans the start-up there; with this the
plan and the model are those of the measured length: L_hat = -g f(q) / ddq.

The estimate is taken only where it means what the formula says: the windup torque of the
nominal model |K_bar_hat_T z| at most WINDUP_FRACTION of the nominal gravity torque, and
|f(q)| at least MIN_GRAVITY_FACTOR (near f = 0 the fall says nothing about L). T_L (5.3) is
0.1 sin(10 t) N m, 1e-4 of the gravity torque at the second sample of the paper's scenario.

The plans by length: the config's ``startup_snap`` at its ``link_length_m`` and one profile per
entry of ``length_plan_lengths_m`` (rows of ``length_plan_snaps``), each designed by LP over the
box with the length known (``python -m rlfj_control.tuning.startup_plan --by-length``);
a length between two of them gets the linear interpolation of their profiles (each ends at
rest, so the interpolation does too). A length outside the table keeps the config as it is.
Each row also says where in the box the rebuilt model's link mass lies
(``length_plan_mass_positions``, as ``model_mass_position``; the box and its bounds do not
move): the mass is not measured (it cancels in the fall), and on the long links the plants
that miss the start-up figure are the heavy ones (docs/design.md section 4).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Largest |K_bar_hat_T z| / (m_hat g L_hat |f(q)|) at which the fall is taken as gravity's alone.
WINDUP_FRACTION = 0.01
#: Smallest |f(q)| (sin q or cos q) at which the fall is measured.
MIN_GRAVITY_FACTOR = 0.1
#: L_hat is rounded to this many decimals of a metre (1 um). The fall measures L to about 2e-4
#: relative (T_L's share of it, check_issue3), so the rounding loses nothing; what it gains:
#: runs of one plant under other gains, whose falls differ only through the first command (about
#: 1e-11 relative), measure the same length and so share one rebuilt law in a batch
#: (rlfj_sim.batch: the tuner's candidates). Other plants of one link length mostly do not: the
#: mass (through T_L) and the rotors and springs (through the first windup) move L_hat by up to
#: 5e-5 relative (1.49990-1.49998 m on the 128 corners of 1.5 m).
LENGTH_DECIMALS = 6


def fall_length(f_q: float, ddq: float, gravity: float, windup_torque: float,
                gravity_torque: float) -> tuple[float | None, str]:
    """(L_hat [m], '') from the fall ddq = -(g / L) f(q) (module docstring), or (None, why not).

    L_hat is rounded to LENGTH_DECIMALS. ``f_q``: sin q or cos q at the sample; ``ddq`` the
    measured link acceleration [rad/s^2];
    ``windup_torque`` |K_bar_hat_T z| and ``gravity_torque`` m_hat g L_hat |f(q)| of the nominal
    model [N m], for the zero-windup rule."""
    if abs(f_q) < MIN_GRAVITY_FACTOR:
        return None, (f'|gravity factor| {abs(f_q):.3g} < {MIN_GRAVITY_FACTOR:g} '
                      '(no fall to measure)')
    if windup_torque > WINDUP_FRACTION * gravity_torque:
        return None, (f'windup torque {windup_torque:.3g} N m > {WINDUP_FRACTION:g} of the '
                      f'gravity torque {gravity_torque:.3g} N m (not a fall from zero windup)')
    L = round(-gravity * f_q / ddq, LENGTH_DECIMALS) if ddq != 0.0 else math.inf
    if not (math.isfinite(L) and L > 0.0):
        return None, f'the link does not fall with gravity (ddq {ddq:.3g} rad/s^2)'
    return L, ''


@dataclass(frozen=True)
class LengthPlans:
    """Start-up snap profiles by link length: ``lengths`` (K,) increasing [m], ``snaps`` (K, N),
    and where in the box the model's link mass lies at each, ``mass_positions`` (K,) [box
    half-widths, parameter model_mass_position]."""

    lengths: np.ndarray
    snaps: np.ndarray
    mass_positions: np.ndarray

    @classmethod
    def from_params(cls, p) -> 'LengthPlans':
        """The config's plan and model_mass_position at its length and the rows of
        ``length_plan_snaps`` and ``length_plan_mass_positions`` at ``length_plan_lengths_m``
        (validated: one row of len(startup_snap) and one position per length)."""
        lengths = [p['link_length_m'][0], *p['length_plan_lengths_m']]
        n = len(p['startup_snap'])
        snaps = [p['startup_snap']] + [p['length_plan_snaps'][k * n:(k + 1) * n]
                                       for k in range(len(p['length_plan_lengths_m']))]
        positions = [p['model_mass_position'], *p['length_plan_mass_positions']]
        order = np.argsort(lengths)
        return cls(np.asarray(lengths, float)[order], np.asarray(snaps, float)[order],
                   np.asarray(positions, float)[order])

    def covers(self, length: float) -> bool:
        """Whether ``length`` lies within the table (from the shortest to the longest)."""
        return bool(self.lengths[0] <= length <= self.lengths[-1])

    def snap(self, length: float) -> list[float]:
        """The profile at ``length`` (within the table), interpolated linearly in the length."""
        return [float(np.interp(length, self.lengths, col)) for col in self.snaps.T]

    def mass_position(self, length: float) -> float:
        """model_mass_position at ``length``, interpolated linearly in the length (held at the
        table's ends)."""
        return float(np.interp(length, self.lengths, self.mass_positions))

    def params_at(self, p: dict, length: float) -> dict:
        """The controller parameter set ``p`` on the measured ``length`` [m] (within the table):
        its link length, the start-up plan at it (:meth:`snap`) and the model's mass there
        (:meth:`mass_position`), nothing left to measure."""
        return dict(p, link_length_m=[length], startup_snap=self.snap(length),
                    model_mass_position=self.mass_position(length), identify_link_length=False)


def kept_length(p, previous) -> float | None:
    """The link length [m] a law of the parameter set ``p`` is built on when it replaces
    ``previous`` on a running loop (a run-time parameter change): the length ``previous``
    measured and was rebuilt on, if ``p`` measures it too (identify_link_length), else None.
    A change does not measure again: the fall is measured at the start only. A length that a
    changed table of plans no longer covers gets the plan at the table's nearest end
    (:meth:`LengthPlans.snap`); past the start-up the plan is not used, the model on the
    measured length is."""
    if not p['identify_link_length']:
        return None
    return getattr(previous, 'identified_length_m', None)
