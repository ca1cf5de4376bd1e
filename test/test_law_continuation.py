"""A run-time parameter change continues the run of ModelDerivativeLaw (continue_from): the
start-up reference, the integral of e_L and the measured acceleration carry over, so the loop
is not re-started; and the step the new gains make fades out (core/transfer.py). Offline
closed loop at the nominal plant, the change at t = 2 s (past the start-up), as the
controller node applies it between two samples."""
import numpy as np
import pytest

from rlfj_control.core.config import node_params
from rlfj_control.core.law import ModelDerivativeLaw, make_law
from rlfj_control.core.params import ParameterError
from rlfj_control.core.transfer import CommandFade, ModelRamp, fade_weight, parameter_steps
from rlfj_sim.offline import lockstep
from rlfj_sim.param_change import SwitchingLaw, main, parse_change, run_with_change
from rlfj_sim.plant import Plant

from conftest import CONFIG

T_CHANGE = 2.0      # [s]


def _run(config: str, change: dict | None = None, carry: bool = True) -> tuple:
    pp = dict(node_params(CONFIG / config, 'plant'), duration_s=2.3)
    return run_with_change(pp, node_params(CONFIG / config, 'controller'), T_CHANGE, change,
                           carry)[1:]


@pytest.mark.parametrize('config', ['tuned.yaml', 'robust.yaml'])   # 'model', 'corrected'
def test_a_rebuilt_law_with_the_same_parameters_continues_the_run_exactly(config):
    u0, e0, _ = _run(config)
    u, e, law = _run(config, change={})
    assert len(u) == len(u0)
    assert np.array_equal(u, u0) and np.array_equal(e, e0)       # bitwise: nothing restarted
    # without carrying the run over, the new law plans a start-up from the state at T_CHANGE
    u_fresh, e_fresh, _ = _run(config, change={}, carry=False)
    k = int(round(T_CHANGE * 1000))
    assert np.max(np.abs(u_fresh[k:] - u0[k:])) > 1.0
    assert np.max(np.abs(e_fresh[k:])) > 10 * np.max(np.abs(e0[k:]))


def test_a_gain_change_keeps_the_start_up_reference_and_the_integral():
    """robust.yaml: k_I_L > 0 integrates e_L after its 1.3 s start-up; a change of k_L at 2 s
    keeps that integral and the ended blend, so tracking stays at its level."""
    u0, e0, _ = _run('robust.yaml')
    u, e, law = _run('robust.yaml', change={'k_L': 3.3})
    k = int(round(T_CHANGE * 1000))
    assert law.gains.k_L == 3.3 and law._xI is not None and law._t0 < 0.01
    assert np.max(np.abs(e[k:])) < 1.2 * np.max(np.abs(e0[k:]))
    assert 0.0 < np.max(np.abs(u[k:] - u0[k:])) < 1.0           # new gains act, no re-start


@pytest.mark.parametrize('change', [{'link_mass_kg': [1.05]}, {'link_mass_kg': [1.5]},
                                    {'K1_Nm_per_rad': [12.0]}])
def test_a_model_change_in_corrected_mode_moves_the_commands_by_little(change):
    """robust.yaml ('corrected'): the measured-acceleration residual compares the measured
    link acceleration with the model's over the last two samples. After a change of the model
    both must be the new model's: with the previous sample's from the old model, a link mass 5 %
    off sent u_m1 from 1.4 to the 50 N m limit at the change (and the fade made it worse)."""
    u0, e0, _ = _run('robust.yaml')
    u, e, law = _run('robust.yaml', change=change)
    k = int(round(T_CHANGE * 1000))
    assert law.continues_run
    assert np.max(np.abs(u[k:] - u0[k:])) < 1.0                  # N m; was 48-51 N m
    assert np.max(np.abs(e[k:])) < 1.5 * np.max(np.abs(e0[k:]))


def test_a_gear_ratio_change_in_corrected_mode_recomputes_the_previous_windup():
    """The previous sample's windup z (3.5) depends on the gear ratio: carried over with the
    old one, a gear ratio 2 % off sent u_m 48.6 N m away from the run without the change and
    e_L to 3.6e-3 rad. With it recomputed, the commands move by the model change itself (the
    plant's gear ratio stays 1: about 3 N m)."""
    u0, e0, _ = _run('robust.yaml')
    u, e, law = _run('robust.yaml', change={'gear_ratio_1': [1.02]})
    k = int(round(T_CHANGE * 1000))
    assert law.continues_run
    assert np.max(np.abs(u[k:] - u0[k:])) < 5.0                  # N m; was 48.6 N m
    assert np.max(np.abs(e[k:])) < 1.5 * np.max(np.abs(e0[k:]))


def test_no_continuation_across_derivative_modes():
    tuned = node_params(CONFIG / 'tuned.yaml', 'controller')
    old = make_law(tuned)
    q, dq = np.array([1.6]), np.array([0.9])
    old.step(0.0, q, dq, q + 0.1, dq, q + 0.1, dq)
    new = make_law(dict(tuned, derivative_mode='corrected'))
    assert type(new) is ModelDerivativeLaw and not new.continue_from(old)
    assert new._t0 is None                   # its first sample will plan a start-up
    assert make_law(dict(tuned, alpha_per_s=20.0), previous=old)._t0 == 0.0


def test_the_command_line_prints_the_figures_and_refuses_a_bad_change(capsys):
    assert main(['--params-file', str(CONFIG / 'robust.yaml'), '--at', '1.5', '--for', '0.2',
                 '--set', 'k_L=3.3']) == 0
    out = capsys.readouterr().out
    assert "{'k_L': 3.3} at t = 1.5 s, the run continued" in out
    assert 'bitwise the same run: False' in out
    with pytest.raises(ParameterError, match="'k_L'"):
        parse_change(['k_L=-1'])
    assert main(['--params-file', str(CONFIG / 'robust.yaml'), '--set', 'no_such=1']) == 2


def test_fade_weight_falls_smoothly_from_one_to_zero():
    s = np.linspace(0.0, 1.0, 1001)
    w = np.array([fade_weight(x) for x in s])
    assert fade_weight(-0.5) == w[0] == 1.0 and w[-1] == fade_weight(1.5) == 0.0
    assert np.all(np.diff(w) <= 0.0)
    slope = np.diff(w) / np.diff(s)
    assert abs(slope[0]) < 1e-5 and abs(slope[-1]) < 1e-5 and np.max(np.abs(slope)) < 1.9


STATES = tuple(np.array([x]) for x in (1.6, 0.9, 1.65, 0.95, 1.66, 0.97))   # made up


def _alpha_change() -> tuple:
    """tuned.yaml's controller without its command limit (at STATES the commands are far
    beyond 50 N m, and clipped they would all be equal), its law stepped at t = 0, and the law
    of alpha 22 continuing it."""
    tuned = dict(node_params(CONFIG / 'tuned.yaml', 'controller'), command_limit_Nm=[0.0, 0.0])
    old = make_law(tuned)
    old.step(0.0, *STATES)
    return tuned, old, make_law(dict(tuned, alpha_per_s=22.0), previous=old)


def test_command_fade_starts_at_the_old_command_and_ends_at_the_new_one():
    tuned, old, new = _alpha_change()
    states = STATES
    fade = CommandFade(old, 0.1)
    u_old = make_law(tuned, previous=old).step(0.001, *states).u_m     # the old gains, same run
    at_change = fade.apply(0.001, states, new.step(0.001, *states)).u_m
    for i in (0, 1):
        assert at_change[i][0] == pytest.approx(u_old[i][0], rel=1e-12)
    assert abs(u_old[0][0] - new.step(0.001, *states).u_m[0][0]) > 100.0     # N m: a step
    later = new.step(0.101, *states).u_m
    assert fade.apply(0.101, states, new.step(0.101, *states)).u_m[0][0] == later[0][0]
    assert fade.done
    with pytest.raises(ValueError, match='> 0'):
        CommandFade(old, 0.0)


def test_fades_of_changes_closer_than_the_fade_time_superpose():
    """Three laws (alpha 25, 22, 20), changes at 1 ms and 51 ms, fades of 0.1 s: at the second
    change the command is the one the first fade gave (continuous); the first step then goes
    on fading on its own clock (gone at 101 ms), the second on its own (gone at 151 ms)."""
    tuned, old, mid = _alpha_change()
    states = STATES
    first = CommandFade(old, 0.1)
    u_old = make_law(tuned, previous=old).step(0.001, *states).u_m[0][0]
    assert first.apply(0.001, states, mid.step(0.001, *states)).u_m[0][0] == pytest.approx(
        u_old, rel=1e-12)
    before = first.apply(0.051, states, mid.step(0.051, *states)).u_m[0][0]
    new = make_law(dict(tuned, alpha_per_s=20.0), previous=mid)
    second = CommandFade(mid, 0.1, old_fade=first)
    assert second.apply(0.051, states, new.step(0.051, *states)).u_m[0][0] == pytest.approx(
        before, rel=1e-12)
    u_mid, u_new = (law.step(0.051, *states).u_m[0][0] for law in (mid, new))
    d_2 = u_mid - u_new           # the second change's step, at its change
    at_101 = second.apply(0.101, states, new.step(0.101, *states)).u_m[0][0]
    assert at_101 == pytest.approx(new.step(0.101, *states).u_m[0][0] + fade_weight(0.5) * d_2,
                                   rel=1e-12)
    assert not second.done
    assert second.apply(0.151, states, new.step(0.151, *states)).u_m[0][0] == (
        new.step(0.151, *states).u_m[0][0])
    assert second.done


@pytest.mark.parametrize('change', [{'K1_Nm_per_rad': [10.2]}, {'link_mass_kg': [1.02]}])
def test_a_model_change_sent_every_sample_keeps_tracking(change):
    """tuned.yaml, the change in 300 steps, one a sample (a slider; the node's own model ramp
    off): each step's fade runs on its own clock. When every change restarted the running
    fades, the past steps never faded and the loop went to the torque limit (K1: 53.8 N m away
    from the run without the change, |e_L| 1.94 rad with param_change --steps 1000 --over 1)."""
    pp = dict(node_params(CONFIG / 'tuned.yaml', 'plant'), duration_s=2.5)
    cp = {**node_params(CONFIG / 'tuned.yaml', 'controller'), 'model_change_ramp_s': 0.0}
    _, u0, e0, _ = run_with_change(pp, cp, T_CHANGE)
    _, u, e, law = run_with_change(pp, cp, T_CHANGE, change, steps=300, over_s=0.299)
    k = int(round(T_CHANGE * 1000))
    assert law.continues_run
    assert np.max(np.abs(u[k:] - u0[k:])) < 5.0     # N m; 0.66 (K1), 2.4 (mass); was 52.8
    assert np.max(np.abs(e[k:])) < 4 * np.max(np.abs(e0[k:]))   # 1.0 x, 2.3 x; was 93 x, 62 x


def test_parameter_steps_steps_numeric_parameters_only():
    cp = node_params(CONFIG / 'tuned.yaml', 'controller')
    steps = parameter_steps(cp, {'K1_Nm_per_rad': [10.2], 'alpha_per_s': 22.0}, 4)
    assert [s['alpha_per_s'] for s in steps] == pytest.approx([24.25, 23.5, 22.75, 22.0])
    assert steps[-1]['K1_Nm_per_rad'] == [10.2]
    with pytest.raises(ParameterError, match="'law' is a string"):
        parameter_steps(cp, {'law': 'pd_gravity'}, 3)


@pytest.mark.parametrize('config, change, ramped, at_once', [
    ('tuned.yaml', {'link_mass_kg': [1.02]}, 2.0, 40.0),
    ('two_link.yaml', {'link_mass_kg': [1.02, 0.51]}, 5.0, 50.0)])
def test_a_model_change_in_model_mode_comes_in_steps(config, change, ramped, at_once):
    """'model' mode trusts its model: one step of 2 % in the link masses moves tuned.yaml's
    u_m by 48.8 N m and loses the 2-link arm (|e_L| 3.67 rad). The node sends it in 100 steps
    over model_change_ramp_s (1 s): 0.65 N m and 2.6 N m, tracking kept."""
    pp = dict(node_params(CONFIG / config, 'plant'), duration_s=3.5)
    cp = node_params(CONFIG / config, 'controller')
    _, u0, e0, _ = run_with_change(pp, cp, T_CHANGE)
    k = int(round(T_CHANGE * 1000))
    _, u, e, law = run_with_change(pp, cp, T_CHANGE, change)
    assert law.continues_run and law.params['link_mass_kg'] == change['link_mass_kg']
    assert np.max(np.abs(u[k:] - u0[k:])) < ramped                       # N m
    assert np.max(np.abs(e[k:])) < 10 * np.max(np.abs(e0[k:]))
    _, u, _, _ = run_with_change(pp, cp, T_CHANGE, {**change, 'model_change_ramp_s': 0.0})
    assert np.max(np.abs(u[k:] - u0[k:])) > at_once


def test_model_ramp_steps_and_where_it_applies():
    tuned = node_params(CONFIG / 'tuned.yaml', 'controller')
    new = {**tuned, 'link_mass_kg': [1.5], 'k_L': 3.0}
    ramp = ModelRamp.between(tuned, new)
    assert len(ramp.sets) == 100 and ramp.sets[-1] == new
    assert ramp.sets[0]['link_mass_kg'] == pytest.approx([1.005]) and ramp.sets[0]['k_L'] == 3.0
    assert ramp.due(2.0) is ramp.sets[0] and ramp.due(2.005) is None
    assert ramp.due(2.01) is ramp.sets[1] and ramp.due(2.5) is ramp.sets[50]
    assert not ramp.done and ramp.due(9.0) is ramp.sets[-1] and ramp.done
    robust = node_params(CONFIG / 'robust.yaml', 'controller')              # 'corrected'
    assert ModelRamp.between(robust, {**robust, 'link_mass_kg': [1.5]}) is None
    assert ModelRamp.between(tuned, {**tuned, 'k_L': 3.0}) is None          # gains: faded
    assert ModelRamp.between(tuned, {**new, 'model_change_ramp_s': 0.0}) is None


def _prepared_run(config: str, change: dict, prepare: bool, plant: dict | None = None):
    """(commands, e_L, the law at the end, the samples whose law step came after a law build)
    of a run of the offline loop with ``change`` at T_CHANGE under SwitchingLaw, its laws built
    between samples (LawChanges.prepare, as the node does) or, ``prepare`` False, at the
    sample of each change."""
    pp = {**node_params(CONFIG / config, 'plant'), 'duration_s': 2.3, **(plant or {})}
    switching = SwitchingLaw(node_params(CONFIG / config, 'controller'), T_CHANGE, change)
    changes, built, on_path = switching.changes, [], []
    build, before = changes.build, changes.before
    changes.build = lambda p, replaces: built.append(1) or build(p, replaces)
    if not prepare:
        changes.prepare = lambda: False

    def counted(t, running=True):
        n = len(built)
        what = before(t, running)
        if len(built) > n:
            on_path.append(t)
        return what
    changes.before = counted
    u, e = [], []

    def observe(k, plant, out):
        u.append((out.u_m[0][0], out.u_m[1][0]))
        e.append(out.e_L[0])
    lockstep(Plant.from_params(pp), switching, int(round(pp['duration_s'] * 1000)), observe)
    return np.array(u), np.array(e), switching.law, on_path


@pytest.mark.parametrize('config, change, plant', [
    ('tuned.yaml', {'link_mass_kg': [1.02], 'k_L': 3.0}, None),     # a ramp of 100 steps
    ('robust.yaml', {'link_mass_kg': [1.05]}, {'link_length_m': [1.3]})])   # a measured length
def test_a_law_built_between_samples_is_the_law_built_at_the_change(config, change, plant):
    """The node builds a change's law between samples (at the parameter call, and a ramp's
    next step after a sample's command is out): the sample of the change only continues the
    run and fades. The run is bitwise the one with every law built at its change; no build
    runs before a law step; and robust.yaml's law, rebuilt on the link length it measured at
    the second sample, is rebuilt on it when the change's law is built ahead."""
    u, e, law, on_path = _prepared_run(config, change, True, plant)
    u_at, e_at, law_at, on_path_at = _prepared_run(config, change, False, plant)
    assert np.array_equal(u, u_at) and np.array_equal(e, e_at)
    steps = 31 if config == 'tuned.yaml' else 1      # the ramp's steps at 2.00, 2.01 .. 2.30 s
    assert on_path == [] and len(on_path_at) == steps
    mass = 1.0 + (change['link_mass_kg'][0] - 1.0) * (0.31 if config == 'tuned.yaml' else 1)
    assert law.params['link_mass_kg'] == [pytest.approx(mass)] and law.continues_run
    if plant:
        assert law.identified_length_m == law_at.identified_length_m == pytest.approx(1.3, 1e-3)


def test_a_gain_step_is_faded_out():
    """tuned.yaml, alpha 25 -> 22 at 2 s: the stiff cascade steps u_m by ~22 N m at once; the
    default change_fade_s (0.1 s) spreads it so that the commands stay within 1 N m of the run
    without the change, and tracking is as before."""
    u0, e0, _ = _run('tuned.yaml')
    u_step, _, _ = _run('tuned.yaml', change={'alpha_per_s': 22.0, 'change_fade_s': 0.0})
    u, e, _ = _run('tuned.yaml', change={'alpha_per_s': 22.0})
    k = int(round(T_CHANGE * 1000))
    assert np.max(np.abs(u_step[k:] - u0[k:])) > 10.0
    assert np.max(np.abs(u[k:] - u0[k:])) < 1.0
    assert np.max(np.abs(e[k:])) < 1.2 * np.max(np.abs(e0[k:]))
