"""The snap-profile start-up plan (core/startup.py), its parameter rule, the law's use of it and
the LP that designs it (rlfj_control.tuning.startup_plan)."""
import numpy as np
import pytest

from rlfj_control.core.bounds import Box
from rlfj_control.core.config import node_params
from rlfj_control.core.params import CONTROLLER_PARAMS, STARTUP_SNAP, ParameterError, validate
from rlfj_control.core.startup import SnapPlan
from rlfj_sim.offline import simulate

from conftest import CONFIG


def test_plan_starts_at_unit_error_acceleration_and_ends_at_rest_c4():
    plan = SnapPlan(STARTUP_SNAP)
    E, E1, E2 = plan(np.array([0.0, 1.0 - 1e-9, 1.0, 1.5]))
    assert (E[0], E1[0], E2[0]) == (0.0, 0.0, 1.0)
    assert np.all(np.abs([E[1], E1[1], E2[1]]) < 1e-9) and E[2] == E1[2] == E2[2] == 0.0
    # E' and E'' are the derivatives of E (central differences, inside and across knots)
    s = np.linspace(-0.01, 0.999, 997)
    h = 1e-5
    for k, (lo, hi) in enumerate(((0, 1), (1, 2))):
        d = (plan(s + h)[lo] - plan(s - h)[lo]) / (2 * h)
        np.testing.assert_allclose(d, plan(s)[hi], atol=1e-6)
    # the snap (4th derivative) is continuous: the torque along the plan has no step
    jerk = lambda x: (plan(x + h)[2] - plan(x - h)[2]) / (2 * h)   # noqa: E731
    snap = (jerk(s + 1e-4) - jerk(s - 1e-4)) / 2e-4
    assert np.max(np.abs(np.diff(snap))) < 5.0


def test_rounded_values_are_projected_and_a_plan_not_at_rest_is_refused():
    exact = SnapPlan(STARTUP_SNAP).snap
    rounded = SnapPlan(np.round(exact, 2))
    assert np.max(np.abs(rounded.snap - exact)) < 0.05
    assert abs(rounded(np.array([1.0 - 1e-12]))[0][0]) < 1e-10
    bad = list(STARTUP_SNAP)
    bad[5] += 20.0
    with pytest.raises(ParameterError, match="'startup_snap'.*end at rest.*misses by"):
        validate(CONTROLLER_PARAMS, {'startup_snap': bad})
    with pytest.raises(ParameterError, match="'startup_shape'.*one of psi, snap"):
        validate(CONTROLLER_PARAMS, {'startup_shape': 'bang'})


def test_psi_shape_is_unchanged_and_snap_shape_follows_the_plan():
    """tuned.yaml ('psi') gives the same reference as before the option; with 'snap' the
    reference's a0 part is a0 T^2 E(tau / T) (checked against the plan directly)."""
    from rlfj_control.core.law import make_law
    from rlfj_sim.offline import setup
    pp = dict(node_params(CONFIG / 'robust.yaml', 'plant'), duration_s=0.01)
    cp = node_params(CONFIG / 'robust.yaml', 'controller')
    plant, law, _ = setup(pp, cp)
    law.step(0.0, *plant.blocks())
    plant.step(np.zeros(1), np.zeros(1))
    law.step(plant.t, *plant.blocks())                  # 'corrected': planned at this sample
    e0, de0, a0, j0 = law._start
    T = cp['startup_s']
    psi_law = make_law(dict(cp, startup_shape='psi'))
    psi_law.__dict__.update(_start=law._start, _t0=law._t0)
    t = law._t0 + np.array([[0.2], [0.7], [1.2]])
    E = SnapPlan(cp['startup_snap'])((t - law._t0) / T)[0]
    # the two references differ by exactly the a0 parts: a0 T^2 E against p psi's a0 tau^2 / 2 psi
    from rlfj_control.core.law import _cutoff
    tau = t - law._t0
    diff = law.reference(t)[0] - psi_law.reference(t)[0]
    np.testing.assert_allclose(diff, -a0 * (T * T * E - 0.5 * tau * tau * _cutoff(tau / T)[0]),
                               atol=1e-12)


def test_snap_plan_keeps_an_off_nominal_plant_the_psi_start_up_loses():
    """random#03 of check_issue3 (m x1.39, L x1.09, K_2 x0.59): robust.yaml with the designed
    snap plan tracks from 1 s; the same config with the psi start-up of 1 s misses 2e-2 rad,
    and diverges without the anti-windup (anti_windup false)."""
    from rlfj_sim.check_issue3 import RANDOM_PLANTS, SEED, random_plants
    cp = node_params(CONFIG / 'robust.yaml', 'controller')
    name, plant, _ = random_plants(node_params(CONFIG / 'robust.yaml', 'plant'), RANDOM_PLANTS,
                                   SEED, Box.from_params(cp))[3]
    plant = dict(plant, duration_s=2.5)
    errors = {}
    runs = (('snap', 'snap', cp['startup_s'], True),
            ('psi', 'psi', 1.0, True),
            ('psi, no anti-windup', 'psi', 1.0, False))
    for key, shape, T, aw in runs:
        trace = simulate(plant, dict(cp, startup_shape=shape, startup_s=T, anti_windup=aw))
        errors[key] = float(np.max(np.abs(trace.e_L[trace.t >= 1.0])))
    assert errors['snap'] <= 2e-2 < errors['psi'], errors
    assert errors['psi, no anti-windup'] > 1.0, errors


def test_design_lp_lowers_the_excess_and_gives_a_plan_at_rest():
    """A small design (6 plants, 12 knots): the designed plan ends at rest and its torque
    excess over the limits is below the least-norm start's."""
    from rlfj_control.tuning.startup_plan import Problem, _excess, design, design_plants
    pp = node_params(CONFIG / 'robust.yaml', 'plant')
    cp = node_params(CONFIG / 'robust.yaml', 'controller')
    plants = design_plants(pp, Box.of(0.5, ['link_mass_kg', 'K1_Nm_per_rad']), 2, 5)
    prob = Problem(pp, cp, plants, 12)
    snap = design(prob, 12, 30.0, 20.0, 0.01, iterations=6, log=lambda *_: None)
    SnapPlan(snap)
    start = design(prob, 12, 30.0, 20.0, 0.01, iterations=0, log=lambda *_: None)
    assert (_excess(prob, prob.torques(snap)[0], 30.0, 20.0)
            < _excess(prob, prob.torques(start)[0], 30.0, 20.0))


def test_length_plan_serves_its_length_and_knows_it():
    """startup_plan --by-length: the plan made over the box at L = 1.5 m (the length known,
    the other seven parameters uncertain; its 128 corners, 10 knots) ends at rest and asks the
    median corner of that length for less peak rotor torque than the shipped plan; the lengths
    must lie in the box and differ from the nominal (whose plan is startup_snap)."""
    from rlfj_control.tuning.startup_plan import Problem, design_plants, length_plan, main
    pp = node_params(CONFIG / 'robust.yaml', 'plant')
    cp = node_params(CONFIG / 'robust.yaml', 'controller')
    snap = length_plan(pp, cp, 1.5, 0, 101, 10, 44.0, 30.0, 0.01)
    SnapPlan(snap)
    rest = [k for k in cp['uncertain_parameters'] if k != 'link_length_m']
    long_pp = dict(pp, link_length_m=[1.5])
    long_cp = dict(cp, link_length_m=[1.5], uncertain_parameters=rest)
    corners = design_plants(long_pp, Box.from_params(long_cp), 0, 101)
    peaks = [np.median(np.abs(Problem(long_pp, long_cp, corners, len(s)).torques(
        np.asarray(s))[0]).max(axis=(1, 2))) for s in (snap, STARTUP_SNAP)]
    assert len(corners) == 128 and peaks[0] < peaks[1] - 1.0, peaks
    for bad in ('0.4,1.5', '1.0,1.5', '1.25,1.6'):
        with pytest.raises(SystemExit, match=r'lengths within \[0.5, 1.5\] m, the box, other '
                                             r'than the nominal 1 m'):
            main(['--by-length', bad])


def test_known_plan_is_made_over_the_box_with_those_parameters_known():
    """startup_plan --known: the plan over the box with the link mass and length known (m, L
    x 1.5; the 64 corners of the other six, 10 knots) ends at rest and serves those corners
    as the plan with the length alone known serves them: the mass moves neither the initial
    error acceleration a0 (the fall, g / L) nor the torque of the light corners, which are in
    no excess, so what a measured mass could add is in the model, not in the plan. --known
    takes the names of the uncertain parameters only."""
    from rlfj_control.tuning.startup_plan import Problem, design_plants, known_plan, main
    pp = node_params(CONFIG / 'robust.yaml', 'plant')
    cp = node_params(CONFIG / 'robust.yaml', 'controller')
    heavy = {'link_mass_kg': [1.5], 'link_length_m': [1.5]}
    both = known_plan(pp, cp, heavy, 0, 101, 10, 44.0, 30.0, 0.01)
    length = known_plan(pp, cp, {'link_length_m': [1.5]}, 0, 101, 10, 44.0, 30.0, 0.01)
    SnapPlan(both)
    rest = [k for k in cp['uncertain_parameters'] if k not in heavy]
    heavy_pp, heavy_cp = dict(pp, **heavy), dict(cp, **heavy, uncertain_parameters=rest)
    corners = design_plants(heavy_pp, Box.from_params(heavy_cp), 0, 101)
    assert len(corners) == 64 and all(c['link_mass_kg'] == [1.5] for c in corners)
    peaks = [np.abs(Problem(heavy_pp, heavy_cp, corners, len(s)).torques(
        np.asarray(s))[0]).max(axis=(1, 2)) for s in (both, length)]
    np.testing.assert_allclose(peaks[0], peaks[1], rtol=1e-6)
    assert 0 < np.sum(peaks[0] <= 50.0) < 64
    with pytest.raises(SystemExit, match=r"--known takes names of \['link_mass_kg'.*got "
                                         r"\['gear_ratio_1'\]"):
        main(['--known', 'gear_ratio_1'])


def test_own_plan_keeps_the_tail_where_no_torque_is_in_excess():
    """The design's steps are taken for the tail first: on a light link (corner+-+----+, L x0.5,
    whose torque stays below the target from the start) the plan made for it alone holds
    |e_s| <= 0.01 rad on [1 s, startup_s] (the least-norm start misses it by 0.087 rad, and a
    step that only kept the excess at zero was refused)."""
    from rlfj_sim.check_issue3 import corner_plants
    from rlfj_control.tuning.startup_plan import Problem, own_plan
    pp = node_params(CONFIG / 'robust.yaml', 'plant')
    cp = node_params(CONFIG / 'robust.yaml', 'controller')
    plant = dict((n, p) for n, p, _ in corner_plants(pp, Box.from_params(cp)))['corner+-+----+']
    snap, peak = own_plan(cp, plant)
    prob = Problem(plant, cp, [plant], len(snap))
    e_s = prob.e_s(np.asarray(snap), prob.plants[0]['a0'], prob.plants[0]['j0'])[0]
    assert np.abs(e_s[prob.t >= 1.0]).max() <= 0.01 + 1e-6 and peak < 44.0, peak


def test_the_plan_of_a_parameter_set_is_kept_and_a_refused_one_is_refused_again():
    """snap_plan: the rules and the law's build of one startup_snap share one plan, equal to
    SnapPlan's; a plan not at rest raises each time (an error is not kept)."""
    from rlfj_control.core.startup import snap_plan
    plan = snap_plan(list(STARTUP_SNAP))
    assert snap_plan(np.array(STARTUP_SNAP)) is plan
    fresh = SnapPlan(STARTUP_SNAP)
    assert np.array_equal(plan.snap, fresh.snap) and np.array_equal(plan.knots, fresh.knots)
    bad = list(STARTUP_SNAP)
    bad[5] += 20.0
    for _ in range(2):
        with pytest.raises(ParameterError, match='end at rest'):
            snap_plan(bad)
