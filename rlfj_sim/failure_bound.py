"""Can the failure figure be met at all? A linear-program bound after actuator 2 fails.

Issue 3 asks, after actuator 2 fails at t = 3 s, max |e_L| <= 5e-2 rad over [4, 10] s with
+/-50 N m. The paper's cascade shares the link torque equally before the failure: both
windups are 1/2 u_L (3.7). So at the failure a controller of that structure that tracks is at
:func:`tracking_state`: q = q_d, dq = dq_d, ddq = ddq_d and z_1 = z_2 (with equal rates),
which fixes every state of the joint through (2.1). From there actuator 1 alone has to carry
the link: its windup must grow (K_bar_1 + K_bar_2) / K_bar_1 times (4 x where K_2 = 3 K_1)
within a second while the link falls.

:func:`failure_verdict` asks :func:`rlfj_sim.startup_bound.start_verdict` the question from
that state, with actuator 2 giving no torque from t_fail on and actuator 1 free (as if the
controller knew of the failure at once, which only helps it): a lower bound on the peak of
|u_1| of any input that keeps |e_L| <= tol on [t_on, t_end] (the chord-tangent relaxation of
m g L sin q over q in [0, pi], and where that leaves it undecided the range-free bound), and an
input that does it, checked open loop on the plant. A lower bound above the limit means that
no controller that is at that state when actuator 2 fails can meet the figure on that plant:
a controller whose windups follow (3.7) and which tracks is near it (within the both-actuator
figure, |e_L| <= 2e-2 rad), not exactly at it, so the verdict is that of the ideal tracking
state. It says nothing of a controller that shares the load unequally before the failure (one
that put the whole load on actuator 1 from the start would lose nothing at the failure),
except for the ones the config's ``load_split`` makes: with 'torque' the tracking state has
equal torques, K_bar_1 z_1 = K_bar_2 z_2 (core/shares.py's balanced_shares with the fitted
springs, taken as exact), so actuator 1's torque has to grow 2 times, not (K_bar_1 + K_bar_2) /
K_bar_1; with 'travel' the torques are in inverse proportion to the springs, so it grows
(K_bar_1 + K_bar_2) / K_bar_2 times and its windup by the same (K_bar_1 + K_bar_2)^-1 of the
load whichever actuator fails.

``python -m rlfj_sim.failure_bound [--config config/robust.yaml] [--only NAME,...]`` prints the
verdict for the nominal plant, check_issue3's 20 seeded plants and the 256 corners (or the ones
named); a plant whose bounds disagree takes about a minute (2 (N + 1) linear programs).
"""
from __future__ import annotations

import argparse
import math
import sys
from functools import partial
from typing import Mapping

import numpy as np

from rlfj_control.core.model import model_from_params
from rlfj_control.core.shares import SPLITS, balanced_shares
from rlfj_sim.startup_bound import Start, StartVerdict, require_sin_link, start_verdict

#: the failure of issue 3's scenario and its figure: actuator 2 fails at T_FAIL [s]; |e_L| <=
#: TOL [rad] from T_ON [s]; the program runs to T_END [s] (a longer horizon only adds
#: constraints, so the bound holds for [T_ON, 10] s as well)
T_FAIL, T_ON, T_END, TOL = 3.0, 4.0, 5.0, 5e-2
#: the positions the relaxation of gravity covers: all of [0, pi], where sin is concave
Q_RANGE = (0.0, math.pi)


def tracking_state(pp: Mapping, cp: Mapping, t: float) -> tuple:
    """The joint's state (q, dq, q_m1, dq_m1, q_m2, dq_m2) at time t [s] when it tracks q_d
    (5.2) exactly with equal windups z_1 = z_2 = z (3.7), z_i = q_mi - q / gamma_i (3.5): from
    (2.1) with the link disturbance T_L (5.3), (K_bar_1 + K_bar_2) z = M ddq_d + m g L sin q_d
    + T_L(t), and its time derivative for the windup rate. With ``cp``'s load_split 'torque'
    the windups carry equal torques instead, z_i = (K_bar_1 + K_bar_2) z / (2 K_bar_i), and
    with 'travel' torques in inverse proportion to the springs, z_i = (K_bar_1 + K_bar_2) z /
    (K_bar_i^2 (1 / K_bar_1 + 1 / K_bar_2))."""
    require_sin_link(pp, 'failure_bound')
    model = model_from_params(pp)
    a, w, c = cp['qd_amplitude_rad'][0], cp['qd_frequency_rad_s'][0], cp['qd_offset_rad'][0]
    q, dq = c + a * math.sin(w * t), a * w * math.cos(w * t)
    ddq, dddq = -a * w * w * math.sin(w * t), -a * w ** 3 * math.cos(w * t)
    M = float(np.ravel(model.links.inertia(np.array([q])))[0])
    mgl = pp['link_mass_kg'][0] * pp['gravity_mps2'] * pp['link_length_m'][0]
    AL, wL = pp['T_L_amplitude_Nm'], pp['T_L_frequency_rad_s']
    KT = float(model.act1.K_bar[0] + model.act2.K_bar[0])
    z = (M * ddq + mgl * math.sin(q) + AL * math.sin(wL * t)) / KT
    dz = (M * dddq + mgl * math.cos(q) * dq + AL * wL * math.cos(wL * t)) / KT
    g1, g2 = float(model.act1.gamma[0]), float(model.act2.gamma[0])
    split = cp.get('load_split', 'windup')
    if split == 'windup':
        f1 = f2 = 1.0
    else:               # the split's shares for the plant's springs, fitted exactly (kappa 1)
        K = np.array([model.act1.K_bar[:1], model.act2.K_bar[:1]], float)
        f1, f2 = (float(f) for f in balanced_shares(K, np.ones((2, 1)), split)[:, 0])
    return (q, dq, q / g1 + f1 * z, dq / g1 + f1 * dz, q / g2 + f2 * z, dq / g2 + f2 * dz)


def split_text(cp: Mapping) -> str:
    """How the tracking state of :func:`tracking_state` shares the load, for ``cp``."""
    split = cp.get('load_split', 'windup')
    return SPLITS[split] if split == 'windup' else f'{SPLITS[split]} (load_split {split})'


def failure_verdict(pp: Mapping, cp: Mapping, t_fail: float = T_FAIL, t_on: float = T_ON,
                    t_end: float = T_END, tol: float = TOL) -> StartVerdict:
    """What the bounds say of the recovery after actuator 2 fails at ``t_fail`` [s] from
    :func:`tracking_state`: peak |u_1| of any input keeping |e_L| <= tol [rad] on [t_on,
    t_end] [s] (lower bound, and an input that does it), against the plant's limit."""
    start = Start(t_fail, tracking_state(pp, cp, t_fail), failed=(2,))
    return start_verdict(pp, cp, tol, t_on=t_on, t_end=t_end, q_range=Q_RANGE, start=start)


def main(argv=None) -> int:
    from rlfj_sim.verdicts import add_plant_arguments, chosen_plants, print_verdicts
    ap = argparse.ArgumentParser(prog='failure_bound', description=__doc__.splitlines()[0])
    add_plant_arguments(ap)
    args = ap.parse_args(argv)
    chosen = chosen_plants(args, 'failure_bound')
    if chosen is None:
        return 2
    _, cp, plants = chosen
    print(f'peak |u_1| to keep |e_L| <= {TOL:g} rad on [{T_ON:g}, {T_END:g}] s after actuator 2 '
          f'fails at {T_FAIL:g} s, from exact tracking with {split_text(cp)}: lower bound '
          '(any input) and an input that does it (checked on the plant)')
    verdict = partial(failure_verdict, cp=cp)
    return 2 if print_verdicts(verdict, plants, args.workers, 'failure_bound') is None else 0


if __name__ == '__main__':
    sys.exit(main())
