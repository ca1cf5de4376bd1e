"""The start-up torque bound (rlfj_sim.startup_bound): a lower bound that real runs respect."""
from __future__ import annotations

import math

import numpy as np
import pytest

from rlfj_control.core.bounds import Box
from rlfj_control.core.config import node_params
from rlfj_sim.offline import simulate
from rlfj_sim.startup_bound import main, peak_torque_bound

from conftest import CONFIG


@pytest.fixture(scope='module')
def tuned():
    return node_params(CONFIG / 'tuned.yaml', 'plant'), node_params(CONFIG / 'tuned.yaml',
                                                                    'controller')


def test_bound_lies_between_the_static_torque_and_a_real_controllers_peak(tuned):
    pp, cp = tuned
    bound = peak_torque_bound(pp, cp)
    # On [1, 1.3] s the link is held near q_d: the springs carry at least gravity minus what
    # M q_dd_d can take off, shared by two actuators whose rotors barely accelerate.
    q_d = math.pi / 2 + math.sin(1.3)
    static = 0.5 * (9.8 * math.sin(q_d + 0.02) - 1.0) - 1.0
    assert static < bound
    # tuned.yaml's run (the limit lifted) keeps |e_L| <= 2e-2 rad from 1 s within the range:
    # one input the LP minimises over, so its peak is above the bound
    trace = simulate(dict(pp, torque_limit_Nm=[1e6, 1e6], duration_s=1.3), cp)
    assert np.max(np.abs(trace.e_L[trace.t >= 1.0])) <= 2e-2
    assert bound <= np.max(np.abs(trace.command))


def test_bound_grows_with_a_tighter_tolerance_and_a_heavier_link(tuned):
    pp, cp = tuned
    base = peak_torque_bound(pp, cp)
    assert peak_torque_bound(pp, cp, tol=1e-3) > base
    assert peak_torque_bound(dict(pp, link_mass_kg=[1.5]), cp) > base


def test_two_link_plant_is_refused_by_name():
    pp = node_params(CONFIG / 'two_link.yaml', 'plant')
    cp = node_params(CONFIG / 'two_link.yaml', 'controller')
    with pytest.raises(ValueError, match='single-link'):
        peak_torque_bound(pp, cp)
    assert main(['--config', str(CONFIG / 'two_link.yaml'), '--plants', '1']) == 2


def test_an_input_found_does_it_on_the_plant_and_needs_at_least_the_bound(tuned):
    pp, cp = tuned
    from rlfj_sim.startup_bound import achievable_start
    peak, err, u = achievable_start(pp, cp)
    assert err <= 2e-2                       # checked on the Plant, open loop
    assert u.shape == (130, 2) and peak == np.max(np.abs(u))
    assert peak_torque_bound(pp, cp) <= peak < 50.0


def test_equal_windups_cost_torque_on_unequal_rotors_only():
    """--windup-gap 0 (z_1 = z_2, as the paper's cascade makes them): on corner+++-+--- (rotor
    inertias 1.5 and 0.5 kg m^2) the bound and the input found grow; on corner++++++-- (both
    actuators alike) the bound is the same with and without, as it must be by symmetry."""
    from rlfj_sim.check_issue3 import corner_plants
    from rlfj_sim.startup_bound import achievable_start
    pp = node_params(CONFIG / 'robust.yaml', 'plant')
    cp = node_params(CONFIG / 'robust.yaml', 'controller')
    named = dict((n, p) for n, p, _ in corner_plants(pp, Box.from_params(cp)))
    unequal, alike = named['corner+++-+---'], named['corner++++++--']
    free, equal = (peak_torque_bound(unequal, cp, windup_gap=g) for g in (None, 0.0))
    assert math.isfinite(equal) and equal > free + 10.0, (free, equal)
    assert peak_torque_bound(alike, cp, windup_gap=0.0) == pytest.approx(
        peak_torque_bound(alike, cp), rel=1e-6)
    (peak_free, err_free, _), (peak_equal, err_equal, _) = (
        achievable_start(unequal, cp, windup_gap=g) for g in (None, 0.0))
    assert err_free <= 2e-2 and err_equal <= 2e-2
    assert peak_equal > 1.5 * peak_free, (peak_free, peak_equal)


def test_range_free_bound_shows_the_heaviest_corner_impossible_within_the_limit():
    """tightened_peak_bound on corner++++++-- (m, L, J x1.5, B x1.5, K x0.5), where the assumed
    position range left the plant undecided (bound 44.2 N m, input found 80-84 N m): with no
    assumed range, no input within +/-50 N m keeps |e_L| <= 2e-2 rad from 1 s on (bound about 79
    N m); with a 100 N m limit the same bound stays below the input achievable_start finds, as
    a lower bound must. The nominal plant swings outside [0, pi] within 50 N m: undecidable
    this way (it is feasible: 7.8 N m). dt 20 ms for speed (10 ms gives 78.64 N m)."""
    from rlfj_sim.startup_bound import achievable_start, tightened_peak_bound
    from rlfj_sim.check_issue3 import corner_plants
    pp = node_params(CONFIG / 'robust.yaml', 'plant')
    cp = node_params(CONFIG / 'robust.yaml', 'controller')
    corner = dict((n, p) for n, p, _ in corner_plants(pp, Box.from_params(cp)))['corner++++++--']
    assert tightened_peak_bound(corner, cp, 50.0, dt=0.02) > 75.0
    loose = tightened_peak_bound(corner, cp, 100.0, dt=0.02)
    peak, err, _ = achievable_start(corner, cp, dt=0.02)
    assert err <= 2e-2 and 50.0 < loose <= peak <= 100.0, (loose, peak, err)
    assert tightened_peak_bound(pp, cp, 50.0, dt=0.02) is None


def test_start_verdict_calls_a_plant_feasible_or_impossible_by_its_limit(tuned):
    """The per-plant verdict check_issue3 --bound prints: the nominal plant has an input within
    +/-50 N m (7.8 N m); with a limit below its lower bound (4.3 N m) it is impossible."""
    from rlfj_sim.startup_bound import start_verdict
    pp, cp = tuned
    v = start_verdict(pp, cp)
    assert v.feasible and not v.impossible and v.low <= v.achieved <= 50.0, v
    tight = start_verdict(dict(pp, torque_limit_Nm=[0.5 * v.low] * 2), cp)
    assert tight.impossible and not tight.feasible, tight
