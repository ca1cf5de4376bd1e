"""The batch simulator is the single-run simulator over arrays: each of its runs equals
rlfj_sim.offline.simulate of its own gains and plant, for both derivative modes, with a fault."""
import numpy as np
import pytest

from rlfj_control.core.bounds import Box
from rlfj_control.core.config import node_params
from rlfj_control.core.model import model_from_params
from rlfj_control.core.params import UNCERTAIN
from rlfj_sim.batch import (GAIN_COLUMNS, figures_of_trace, gain_row, gains_of_rows,
                            plants_params, row_params, sample_plants, simulate_batch)
from rlfj_sim.check_issue3 import run_figures
from rlfj_sim.offline import parse_fault, simulate

from conftest import CONFIG

TOL_RAD = 1e-9


def candidates(cp, count, seed):
    """Row 0: the config's gains; the others scaled by factors in [0.7, 1.3]."""
    rng = np.random.default_rng(seed)
    f = rng.uniform(0.7, 1.3, size=(count, len(GAIN_COLUMNS)))
    f[0] = 1.0
    return gain_row(cp) * f


def single_params(pp, cp, row, scale):
    """The plain parameter sets (lists, as a params file gives them) of one batch element."""
    p = dict(pp)
    for i, name in enumerate(UNCERTAIN):
        p[name] = [float(v) for v in np.asarray(pp[name]) * scale[i]]
    return p, dict(cp, **row_params(row))


@pytest.mark.parametrize('config, duration', [('tuned.yaml', 1.2), ('paper.yaml', 1.0),
                                              ('robust.yaml', 1.2)])
def test_every_batch_run_equals_its_single_run(config, duration):
    pp = node_params(CONFIG / config, 'plant')
    cp = node_params(CONFIG / config, 'controller')
    cp['identify_link_length'] = False     # one law per measured length then (test_length_id.py)
    pp['duration_s'] = duration
    faults = [parse_fault('joint1:2@0.6', pp['joints'])]
    rows = candidates(cp, 3, seed=1)
    scales = sample_plants(1, 2, seed=2, box=Box.of(0.5))
    batch = simulate(plants_params(pp, scales), cp, faults, gains_of_rows(rows), (3, 2))
    assert batch.x.shape == (int(duration * 1000) + 1, 3, 2, 6)
    assert [(f.at_time, f.actuator) for f in batch.faults] == [(0.6, 2)]
    worst = 0.0
    for c in range(3):
        for p in range(2):
            one = simulate(*single_params(pp, cp, rows[c], scales[p]), faults)
            worst = max(worst, np.max(np.abs(one.x - batch.x[:, c, p])))
            assert np.max(np.abs(one.command - batch.command[:, c, p])) <= 1e-6
            assert np.all(one.applied[one.t > 0.6, 1] == 0.0)
    assert worst <= TOL_RAD
    # the runs differ from each other: the batch is not one run broadcast
    assert np.max(np.abs(batch.x[:, 1, 0] - batch.x[:, 0, 0])) > 1e-6
    assert np.max(np.abs(batch.x[:, 0, 1] - batch.x[:, 0, 0])) > 1e-6


def test_streamed_figures_equal_the_figures_of_the_recorded_runs():
    """simulate_batch's figures (accumulated per sample) = run_figures of each single run."""
    pp = node_params(CONFIG / 'tuned.yaml', 'plant')
    cp = node_params(CONFIG / 'tuned.yaml', 'controller')
    pp['duration_s'] = 4.2
    faults = [parse_fault('joint1:2@3.0', pp['joints'])]
    rows = candidates(cp, 2, seed=3)
    scales = sample_plants(1, 2, seed=4, box=Box.of(0.5))[1:]           # one random plant
    figs = simulate_batch(pp, cp, rows, scales, faults)
    for c in range(2):
        for p in range(1):
            pp1, cp1 = single_params(pp, cp, rows[c], scales[p])
            trace = simulate(pp1, cp1, faults)
            ref = run_figures(trace, pp1['torque_limit_Nm'], model_from_params(pp1))
            for key in ('max_e_1_10', 'max_e_4_10', 'max_e', 'rms_um1_4_10', 'tv_um1_per_s',
                        'tv_um2_per_s', 'max_u_1_10', 'last_at_limit_s'):
                assert figs[key][c, p] == pytest.approx(ref[key], rel=1e-9, abs=1e-12), key
            # the same figures from a recorded trace (what tune computes from a ROS bag)
            replay = figures_of_trace(trace, pp1['torque_limit_Nm'])
            for key, value in replay.items():
                assert figs[key][c, p] == pytest.approx(value, rel=1e-9, abs=1e-12), key
    assert figs['max_e_4_10'][0, 0] != figs['max_e_4_10'][1, 0]      # two different runs


@pytest.mark.parametrize('call, words', [
    (lambda pp, cp: gains_of_rows(np.ones((2, 5))), r'expected an array \(C, 11\)'),
    (lambda pp, cp: gains_of_rows(-np.ones((1, 11))), "candidate gains: parameter 'alpha_per_s'"),
    (lambda pp, cp: plants_params(pp, np.ones((2, 3, 1))), r'expected an array \(P, 8, 1\)'),
    (lambda pp, cp: plants_params(pp, np.zeros((2, 8, 1))), 'must be finite and > 0'),
    (lambda pp, cp: sample_plants(1, 0, 1, box=Box.of(0.5)), 'need at least 1'),
    (lambda pp, cp: sample_plants(1, 3, 1, Box.of(1.5)), 'every relative bound must be in'),
    (lambda pp, cp: simulate_batch(pp, dict(cp, law='pd_gravity'), np.ones((1, 11)),
                                   np.ones((1, 8, 1))), "tunes law 'robust'"),
])
def test_bad_arguments_give_one_line_errors(call, words):
    pp = node_params(CONFIG / 'tuned.yaml', 'plant')
    cp = node_params(CONFIG / 'tuned.yaml', 'controller')
    with pytest.raises(ValueError, match=words) as exc:
        call(pp, cp)
    assert '\n' not in str(exc.value)


def test_candidates_split_over_two_processes_give_the_same_figures():
    pp = node_params(CONFIG / 'tuned.yaml', 'plant')
    cp = node_params(CONFIG / 'tuned.yaml', 'controller')
    pp['duration_s'] = 4.1                   # every window of the figures non-empty
    faults = [parse_fault('joint1:2@3.0', pp['joints'])]
    rows = candidates(cp, 3, seed=5)
    scales = sample_plants(1, 2, seed=6, box=Box.of(0.5))
    seen = []
    one = simulate_batch(pp, cp, rows, scales, faults)
    two = simulate_batch(pp, cp, rows, scales, faults, seen.append, workers=2)
    by_plant = simulate_batch(pp, cp, rows[:1], scales, faults, workers=2)   # plants split
    assert one.keys() == two.keys() == by_plant.keys()
    for key in one:
        assert np.array_equal(one[key], two[key], equal_nan=True), key
        assert np.array_equal(one[key][:1], by_plant[key], equal_nan=True), key
    assert seen == list(range(4101))         # progress: every sample once, in order
    assert np.all(np.isfinite(one['rms_um1_4_10']))


def test_check_issue3_and_the_tuner_draw_their_plants_from_one_stream():
    """random_plants (check_issue3) and sample_plants (tune) both take draw_scales: the same
    seed gives the same plants, but for sample_plants' nominal plant 0; a parameter the box
    takes as known stays at 1 without shifting the draws of the others."""
    from rlfj_sim.batch import draw_scales
    from rlfj_sim.check_issue3 import random_plants
    pp = node_params(CONFIG / 'two_link.yaml', 'plant')
    box = Box.of(0.5)
    named = random_plants(pp, 5, 9, box)
    drawn = np.array([[scale[name] for name in UNCERTAIN] for _, _, scale in named])
    assert np.array_equal(drawn, draw_scales(2, 5, 9, box))
    sampled = sample_plants(2, 5, 9, box)
    assert np.all(sampled[0] == 1.0) and np.array_equal(sampled[1:], drawn[1:])
    for (_, p, scale) in named:
        assert p['K1_Nm_per_rad'] == [v * s for v, s in zip(pp['K1_Nm_per_rad'],
                                                            scale['K1_Nm_per_rad'])]
    known = Box.of(0.5, [n for n in UNCERTAIN if n != 'link_length_m'])
    partly = draw_scales(2, 5, 9, known)
    i = UNCERTAIN.index('link_length_m')
    assert np.all(partly[:, i] == 1.0)
    others = [k for k in range(len(UNCERTAIN)) if k != i]
    assert np.array_equal(partly[:, others], drawn[:, others])
