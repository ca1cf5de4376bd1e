"""The compiled kernels of the laws (rlfj_control.core.law_kernel) against numpy and the model:
their sums are numpy's, the 'model' law's nominal link model is the one of core/model.py, and a
batch is its runs one by one."""
import numpy as np
import pytest
import yaml

from benchmarks.system import with_joints

from rlfj_control.core import bounds as bnd
from rlfj_control.core import law_kernel as kernel
from rlfj_control.core.config import node_params
from rlfj_control.core.law import make_law

from conftest import CONFIG

RNG = np.random.default_rng(11)


@pytest.mark.parametrize('n', [1, 2, 3, 7, 8, 9, 16, 49, 127, 128, 129, 250, 257, 600, 1000])
def test_sum_is_numpys_add_reduce_bit_for_bit(n):
    for _ in range(50):
        a = RNG.standard_normal(n) * 10.0 ** RNG.uniform(-4, 4, n)
        assert kernel._pairwise(a, 0, n) == np.add.reduce(a)
        assert kernel._sumsq(a, np.empty(n)) == np.add.reduce(a * a)


@pytest.mark.parametrize('config', ['tuned.yaml', 'two_link.yaml'])
def test_kernel_link_model_is_the_models(config):
    """M a + V_m v + G, the forward dynamics (3.42) and the residual bound of
    bounds.link_residual, at random points: single link bitwise, the 2-link arm's 2 x 2 solve
    to rounding."""
    law = make_law(node_params(CONFIG / config, 'controller'))
    kind, conv, lp = law._k[:3]
    links, rb, n = law.links, law.rbounds, law.n
    for _ in range(200):
        q, dq, v, a, tau = (RNG.normal(scale=3.0, size=n) for _ in range(5))
        np.testing.assert_array_equal(kernel._mv(kind, conv, lp, q, dq, v, a, np.empty(n)),
                                      links.mv_b(q, dq, v, a))
        for sigma_Y in (law.sigma, 1.0):
            assert (kernel._link_residual(kind, conv, lp, rb.delta_theta, q, dq, v, a,
                                          law.sigma, sigma_Y, np.empty(n))
                    == bnd.link_residual(links, rb, q, dq, v, a, law.sigma, sigma_Y))
        got = kernel._forward(kind, conv, lp, q, dq, tau, np.empty(n))
        want = links.forward_b(q, dq, tau)
        if kind == kernel.SINGLE:
            np.testing.assert_array_equal(got, want)
        else:
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


def test_a_batch_is_its_runs_one_by_one():
    """The kernel loops over the flattened batch: each run of a batch of states gives the
    numbers of that run alone (same code, no batch arithmetic to round differently)."""
    cp = node_params(CONFIG / 'tuned.yaml', 'controller')
    states = RNG.normal(size=(4, 6, 1)) * [[0.1], [1.0], [0.1], [1.0], [0.1], [1.0]]
    states[:, 0] += np.pi / 2
    states[:, 2] += np.pi / 2
    states[:, 4] += np.pi / 2
    batch = make_law(cp).step(0.0, *np.moveaxis(states, 1, 0))
    for k in range(4):
        one = make_law(cp).step(0.0, *states[k])
        for i in (0, 1):
            assert np.array_equal(batch.u_m[i][k], one.u_m[i])
            assert np.array_equal(batch.Pi[i][k], one.Pi[i])
        assert batch.rho_L[k] == one.rho_L


def test_the_kernel_clips_each_actuator_to_its_own_limit():
    """command_limit_Nm is applied in the kernel, per actuator: the commands are those of the
    law without a limit, clipped to [-L_i, L_i], and nothing else of the sample changes."""
    cp = node_params(CONFIG / 'tuned.yaml', 'controller')
    states = RNG.normal(size=(6, 40, 1)) * [[[0.1]], [[1.0]], [[0.1]], [[1.0]], [[0.1]], [[1.0]]]
    states[0::2] += np.pi / 2
    free = make_law(dict(cp, command_limit_Nm=[0.0, 0.0])).step(0.0, *states)
    limited = make_law(dict(cp, command_limit_Nm=[3.0, 0.5])).step(0.0, *states)
    for i, lim in enumerate((3.0, 0.5)):
        assert np.any(np.abs(free.u_m[i]) > lim)
        assert np.array_equal(limited.u_m[i], np.clip(free.u_m[i], -lim, lim))
        assert np.array_equal(limited.Pi[i], free.Pi[i])


@pytest.mark.parametrize('smooth', [False, True])
def test_a_paper_law_batch_is_its_runs_one_by_one(tmp_path, smooth):
    """RobustLaw's compiled path (law_kernel.paper_step: n > 1 or a batch) gives each run of
    a batch the numbers of that run alone, here for three joints."""
    path = tmp_path / 'paper3.yaml'
    path.write_text(yaml.safe_dump(with_joints(CONFIG / 'paper.yaml', 3)))
    cp = dict(node_params(path, 'controller'), smooth_norms=smooth)
    states = RNG.normal(size=(6, 5, 3))
    batch = make_law(cp).step(0.7, *states)
    for k in range(5):
        one = make_law(cp).step(0.7, *states[:, k])
        for i in (0, 1):
            assert np.array_equal(batch.u_m[i][k], one.u_m[i])
            assert np.array_equal(batch.eta[i][k], one.eta[i])
        assert batch.rho_pi[1][k] == one.rho_pi[1] and batch.x_norm[k] == one.x_norm


_NO_COMPILE_AFTER_WARM_UP = '''
from pathlib import Path
from numba.core.registry import CPUDispatcher
from rlfj_control.core import law_kernel as k
from rlfj_control.core.config import node_params
from rlfj_control.core.startup import snap_plan
from rlfj_sim.offline import paper_failure, simulate
k.warm_up()
def signatures():
    return {n: len(v.signatures) for n, v in vars(k).items() if isinstance(v, CPUDispatcher)}
before = signatures()
for name, length, seconds in (('robust.yaml', 1.4, 3.2), ('tuned.yaml', None, 0.1),
                              ('two_link.yaml', None, 0.1), ('paper.yaml', None, 0.1)):
    pp, cp = (node_params(Path('config') / name, s) for s in ('plant', 'controller'))
    if length:
        pp = dict(pp, link_length_m=[length])
    simulate(dict(pp, duration_s=seconds), cp, paper_failure(pp['joints']))
snap_plan(node_params(Path('config/robust.yaml'), 'controller')['startup_snap'])([0.5])
after = signatures()
print({n: (before[n], after[n]) for n in before if after[n] != before[n]})
'''


def test_the_laws_run_on_the_kernels_warm_up_compiles():
    """A law's kernel arguments have the types warm_up compiles (scripts/setup.sh runs it), so
    no node's first sample waits for numba: robust.yaml with its length measurement, start-up
    plan, anti-windup and a failure, tuned.yaml, two_link.yaml and paper.yaml add no signature
    to any kernel in a fresh process. (A read-only snap plan once added one to step: the
    controller of a fresh clone stalled some 15 s at start-up and the plant resent its sample.)"""
    import subprocess
    import sys
    from conftest import ROOT
    res = subprocess.run([sys.executable, '-c', _NO_COMPILE_AFTER_WARM_UP], cwd=ROOT,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == '{}', res.stdout
