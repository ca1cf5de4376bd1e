"""identify_link_length (core/length_id.py): the link length from the first fall, the plans by
length, the law rebuilt on the measured length, its parameter rules and the batch simulator's
one law per measured length."""
import numpy as np
import pytest

from rlfj_control.core.bounds import Box
from rlfj_control.core.config import node_params
from rlfj_control.core.length_id import LengthPlans, fall_length
from rlfj_control.core.law import build_law, continue_run, make_law
from rlfj_control.core.params import CONTROLLER_PARAMS, ParameterError, validate
from rlfj_control.core.startup import SnapPlan
from rlfj_sim.batch import gain_row, gains_of_rows, simulate_batch
from rlfj_sim.check_issue3 import corner_plants, meets_figures, pair
from rlfj_sim.offline import lockstep, setup

from conftest import CONFIG

PP = node_params(CONFIG / 'robust.yaml', 'plant')
CP = node_params(CONFIG / 'robust.yaml', 'controller')


def _first_samples(pp, cp, seconds=0.005, windup_rad=0.0):
    """The law after the first samples of a run (the plant's rotor 1 wound up by windup_rad)."""
    plant, law, _ = setup(dict(pp, duration_s=seconds), cp)
    x = plant.x.copy()
    x[2] += windup_rad                              # q_m1: z_1 = q_m1 - q / Gamma_1 (3.5)
    plant.start_at(0.0, x)
    lockstep(plant, law, int(round(seconds / plant.dt)), lambda *a: None)
    return law


def test_fall_length_is_the_formula_where_the_rule_holds_and_says_why_not_elsewhere():
    assert fall_length(1.0, -9.8 / 1.3, 9.8, 0.0, 9.8)[0] == pytest.approx(1.3, rel=1e-12)
    assert fall_length(-0.5, 9.8 * 0.5 / 0.7, 9.8, 0.0, 4.9)[0] == pytest.approx(0.7, rel=1e-12)
    assert 'no fall to measure' in fall_length(0.05, -1.0, 9.8, 0.0, 0.5)[1]
    assert 'not a fall from zero windup' in fall_length(1.0, -9.8, 9.8, 0.2, 9.8)[1]
    assert 'does not fall' in fall_length(1.0, 2.0, 9.8, 0.0, 9.8)[1]
    assert fall_length(1.0, 0.0, 9.8, 0.0, 9.8)[0] is None
    assert fall_length(1.0, -9.8 / (1.3 + 4e-7), 9.8, 0.0, 9.8)[0] == 1.3   # to 1 um


def test_plans_by_length_hold_the_config_plan_and_interpolate_to_plans_at_rest():
    plans = LengthPlans.from_params(CP)
    assert list(plans.lengths) == [1.0, *CP['length_plan_lengths_m']]
    np.testing.assert_array_equal(plans.snaps[0], CP['startup_snap'])
    np.testing.assert_array_equal(plans.snap(1.5), plans.snaps[-1])
    mid = plans.snap(1.375)
    np.testing.assert_allclose(mid, 0.5 * (plans.snaps[1] + plans.snaps[2]))
    assert np.max(np.abs(SnapPlan(mid).snap - mid)) < 1e-3     # ends at rest, to the rounding
    assert plans.covers(1.0) and plans.covers(1.5) and not plans.covers(0.99)


@pytest.mark.parametrize('length', [1.1, 1.4])
def test_law_measures_the_plant_length_and_rebuilds_its_model_and_plan_on_it(length):
    law = _first_samples(dict(PP, link_length_m=[length], link_mass_kg=[1.3]), CP)
    assert law.identified_length_m == law.measured_length_m == pytest.approx(length, rel=1e-4)
    assert 'rebuilt on it' in law.length_note
    assert law.nominal.links.length[0] == law.identified_length_m
    plans = LengthPlans.from_params(CP)
    # the mass is not measured: the table says where in the box the model takes it
    u_m = Box.from_params(CP).mass
    assert law.nominal.links.mass[0] == pytest.approx(
        CP['link_mass_kg'][0] * (1 + u_m * plans.mass_position(law.identified_length_m)))
    assert f'model link mass {law.nominal.links.mass[0]:.4g} kg' in law.length_note
    want = plans.snap(law.identified_length_m)
    np.testing.assert_allclose(law.plan.snap, want, atol=1e-3)
    assert law.length_plans is None                               # measured once


def test_a_length_outside_the_plans_or_a_start_off_zero_windup_keeps_the_config():
    short = _first_samples(dict(PP, link_length_m=[0.7]), CP)
    assert short.identified_length_m is None and short.nominal.links.length[0] == 1.0
    assert short.measured_length_m == pytest.approx(0.7, rel=1e-4)
    assert f'link length {short.measured_length_m:.5g} m measured' in short.length_note
    assert 'outside the plans by length [1, 1.5] m; the config stays' in short.length_note
    law = _first_samples(dict(PP, link_length_m=[1.4]), CP, windup_rad=0.01)
    assert law.measured_length_m is None and 'not a fall from zero windup' in law.length_note
    assert law.nominal.links.length[0] == 1.0
    off = _first_samples(dict(PP, link_length_m=[1.4]), dict(CP, identify_link_length=False))
    assert off.identified_length_m is None and off.length_note is None


def test_a_parameter_change_after_the_measurement_keeps_the_measured_length():
    law = _first_samples(dict(PP, link_length_m=[1.4]), CP)
    changed = make_law(dict(CP, k_L=4.0), previous=law)
    assert changed.continues_run and changed.identified_length_m == law.identified_length_m
    assert changed.nominal.links.length[0] == law.identified_length_m
    assert changed.gains.k_L == 4.0
    np.testing.assert_array_equal(changed.plan.snap, law.plan.snap)


def _continued(law_of_change, seconds=0.3):
    """u_m of a 1.4 m plant's run whose law is replaced at 0.1 s by ``law_of_change(law)``
    (it continues the run), and that law."""
    plant, law, _ = setup(dict(PP, link_length_m=[1.4], duration_s=0.1), CP)
    lockstep(plant, law, 100, lambda *a: None)
    new = law_of_change(law)
    u = []
    lockstep(plant, new, int(round(seconds * 1000)), lambda k, p, out: u.append(np.array(out.u_m)))
    return np.array(u), new


def test_a_change_builds_on_the_measured_length_at_once_the_law_a_rebuild_would_make():
    """build_law(p, replaces=law) builds the change's law on the link length law measured in
    one build (at the parameter call, core/transfer.py); it is the law that one built on the
    config's length becomes when it continues the run and rebuilds on that length
    (continue_from), bitwise over the next 0.3 s."""
    p = dict(CP, k_L=4.0)
    at_once = build_law(p, replaces=_first_samples(dict(PP, link_length_m=[1.4]), CP))
    assert at_once.length_plans is None and at_once.identified_length_m is not None
    assert at_once.nominal.links.length[0] == at_once.identified_length_m
    unmeasured = build_law(p)
    assert unmeasured.nominal.links.length[0] == 1.0 and unmeasured.length_plans is not None

    def rebuilt_at_the_change(law):
        new = build_law(p)
        continue_run(new, law)
        return new
    u, direct = _continued(lambda law: make_law(p, previous=law))
    u_rebuilt, rebuilt = _continued(rebuilt_at_the_change)
    assert direct.identified_length_m == rebuilt.identified_length_m == pytest.approx(1.4, 1e-4)
    assert direct.continues_run and rebuilt.continues_run
    assert np.array_equal(u, u_rebuilt)


def test_identification_serves_a_heavy_corner_that_the_config_alone_does_not():
    """corner++------ (m and L x 1.5, the rest x 0.5): with the nominal length's plan and model
    it misses the figures (check_issue3's list); measuring its length serves it."""
    name, plant, _ = next(r for r in corner_plants(PP, Box.from_params(CP))
                          if r[0] == 'corner++------')
    assert not meets_figures(*pair(plant, dict(CP, identify_link_length=False)))
    assert meets_figures(*pair(plant, CP))


def test_the_heavy_model_on_a_long_link_serves_a_corner_that_the_central_one_does_not():
    """corner++-+---+ (m, L, J2, K2 x 1.5, the rest x 0.5): with the length measured and the
    model's mass at the box's centre it misses 2e-2 rad with both actuators (0.0256 rad,
    check_issue3 before length_plan_mass_positions); with the default table's heavy model
    (1.75 kg) it meets every figure."""
    name, plant, _ = next(r for r in corner_plants(PP, Box.from_params(CP))
                          if r[0] == 'corner++-+---+')
    central = dict(CP, length_plan_mass_positions=[0.0, 0.0])
    assert not meets_figures(*pair(plant, central))
    assert meets_figures(*pair(plant, CP))


def test_batch_shares_a_law_among_runs_of_one_length_and_gives_single_run_figures():
    """simulate_batch with identify_link_length: the runs whose law rebuilds on the measured
    length go in one batch per length and plant, over both candidates (1.4 m, 1.2 m, and 1.4 m
    with another rotor inertia, whose first windup moves the measured length by some um), the
    runs outside the plans by length (0.7, 0.8 m) in one batch of the config without the
    measurement per candidate; each run's figures are its single run's, and the progress
    counts every sample once, in order. One law serves the candidates of a plant; a law whose
    runs measure different lengths refuses them."""
    pp = dict(PP, duration_s=1.5)
    lengths = (1.4, 0.7, 1.2, 1.4, 0.8)
    scales = np.ones((len(lengths), 8, 1))
    scales[:, 1, 0] = lengths                                    # link_length_m, nominal 1 m
    scales[3, 2, 0] = 1.3                                        # J1_kgm2: another rotor
    rows = gain_row(CP)[None] * np.array([[1.0], [1.1]])         # two candidates
    calls = []
    figs = simulate_batch(pp, CP, rows, scales, on_sample=calls.append)
    assert calls == list(range(1501))
    for c in range(2):
        for p in range(len(lengths)):
            single = simulate_batch(pp, CP, rows[c:c + 1], scales[p:p + 1])
            for key in ('max_e_1_10', 'max_u_1_10', 'last_at_limit_s', 'finite'):
                assert figs[key][c, p] == pytest.approx(single[key][0, 0], rel=1e-9), key
    plant, law, _ = setup(dict(PP, link_length_m=[1.4]), CP, (), gains_of_rows(rows), (2, 1))
    lockstep(plant, law, 2, lambda *a: None)
    assert law.identified_length_m == pytest.approx(1.4, rel=1e-4)
    two = dict(PP, link_length_m=[[1.4], [1.2]])
    plant, law, _ = setup(two, CP, batch_shape=(2, 1))
    with pytest.raises(ValueError, match='measured different ones: 1.19.* m, 1.39.* m'):
        lockstep(plant, law, 2, lambda *a: None)


def test_parameter_rules_name_what_identification_needs():
    with pytest.raises(ParameterError, match="'identify_link_length'.*'corrected'"):
        validate(CONTROLLER_PARAMS, dict(CP, derivative_mode='model'))
    with pytest.raises(ParameterError,
                       match="'length_plan_lengths_m'.*none equal to link_length_m"):
        validate(CONTROLLER_PARAMS, dict(CP, length_plan_lengths_m=[1.0, 1.5]))
    with pytest.raises(ParameterError, match="'length_plan_snaps'.*entries per length"):
        validate(CONTROLLER_PARAMS, dict(CP, length_plan_snaps=CP['length_plan_snaps'][:40]))
    bad = list(CP['length_plan_snaps'])
    bad[45] += 20.0
    with pytest.raises(ParameterError, match="'length_plan_snaps'.*ends at rest"):
        validate(CONTROLLER_PARAMS, dict(CP, length_plan_snaps=bad))
    with pytest.raises(ParameterError,
                       match="'length_plan_mass_positions'.*one entry per length"):
        validate(CONTROLLER_PARAMS, dict(CP, length_plan_mass_positions=[1.0]))
    with pytest.raises(ParameterError, match="'length_plan_mass_positions'.*<= 3"):
        validate(CONTROLLER_PARAMS, dict(CP, length_plan_mass_positions=[1.0, 3.5]))
    # not identifying: the table is not checked against the config
    validate(CONTROLLER_PARAMS, dict(CP, identify_link_length=False, length_plan_lengths_m=[1.0]))
