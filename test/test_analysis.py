"""analyze / compare / the guarantee check: metrics, figures, bad input (issue 4, items 1-3, 6)."""
from __future__ import annotations

import json

import numpy as np

from rlfj_control.analysis.figures import Run, write_fig23


def test_fig23_png_and_json_hold_the_series(tmp_path):
    t = np.linspace(0.0, 4.0, 401)
    e = 1e-3 * np.sin(t)
    runs = [Run('a', t, e, np.cos(t), 2.0 * t, -t, fault_time=3.0),
            Run('b', t, np.stack((e, 2 * e), axis=1), np.zeros((401, 2)), t[:, None] * [1, 2],
                t[:, None] * [3, 4], joints=['j1', 'j2'])]
    png, js = write_fig23(runs, tmp_path / 'sub' / 'fig.png', title='test')
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    data = json.loads(js.read_text())
    assert [p[0] for p in data['panels']] == ['e_L', 'de_L', 'tau_1', 'tau_2']
    assert data['runs'][0]['fault_time_s'] == 3.0 and data['runs'][1]['fault_time_s'] is None
    assert np.allclose(data['runs'][0]['series']['tau_1']['joints']['joint1'], 2.0 * t)
    assert np.allclose(data['runs'][1]['series']['e_L']['joints']['j2'], 2 * e)
