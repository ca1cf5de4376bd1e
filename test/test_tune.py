"""tune: a quick seeded search writes a params file the nodes load, whose score is the one
tune printed, a trade-off plot and the candidate table; bad input gives one-line errors."""
import re

import numpy as np
import pytest

from rlfj_control.core.bounds import Box
from rlfj_control.core.config import node_params
from rlfj_control.tuning.tune import evaluate, main
from rlfj_sim.batch import gain_row, sample_plants

from conftest import CONFIG

DURATION = '4.5'


def test_quick_tune_writes_a_loadable_params_file_with_the_printed_score(tmp_path, capsys):
    out = tmp_path / 'tune'
    assert main(['--params-file', str(CONFIG / 'tuned.yaml'), '--quick', '--seed', '5',
                 '--duration', DURATION, '--out', str(out), '--no-ros', '--no-progress']) == 0
    text = capsys.readouterr().out
    printed = float(re.search(r'^best: +score (\S+)', text, re.M).group(1))
    base = float(re.search(r'^params file: score (\S+)', text, re.M).group(1))
    assert printed <= base
    cp = node_params(out / 'params.yaml', 'controller')          # what the node loads
    pp = node_params(out / 'params.yaml', 'plant')
    assert pp == node_params(CONFIG / 'tuned.yaml', 'plant')
    original = node_params(CONFIG / 'tuned.yaml', 'controller')
    assert {k for k in cp if cp[k] != original[k]} <= {
        'alpha_per_s', 'k_L', 'k_eta', 'k_pi', 'eps_L', 'eps_eta', 'eps_pi'}
    # the score of the written gains, evaluated afresh on the same seeded plants
    pp['duration_s'] = float(DURATION)
    scales = sample_plants(1, 2, 5 + 1, Box.from_params(cp))
    scores, _, _ = evaluate(pp, cp, gain_row(cp)[None], scales)
    assert scores.score[0] == pytest.approx(printed, rel=1e-9)
    assert (out / 'tradeoff.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    rows = (out / 'candidates.csv').read_text().splitlines()
    assert len(rows) == 1 + 4 and rows[0].startswith('round,alpha_per_s,k_L')
    assert np.isclose(min(float(r.split(',')[12]) for r in rows[1:]), printed, rtol=1e-9)


@pytest.mark.parametrize('args, words', [
    (['--params-file', 'no/such.yaml'], 'cannot read parameters file'),
    (['--params-file', str(CONFIG / 'tuned.yaml'), '--span', '0.5'], 'span must be > 1'),
    (['--params-file', str(CONFIG / 'tuned.yaml'), '--plants', '0'], '--plants must be >= 1'),
    (['--params-file', str(CONFIG / 'tuned.yaml'), '--duration', '2'], '--duration must be > 3'),
])
def test_bad_input_is_one_line(tmp_path, capsys, args, words):
    assert main(args + ['--out', str(tmp_path / 'o'), '--no-ros', '--no-progress']) == 2
    err = capsys.readouterr().err
    assert words in err and err.count('\n') == 1 and err.startswith('tune: ')
