"""RobustLaw's faster step (issue 5) computes what (3.1)-(3.18) say, to rounding.

An independent evaluation of the paper's formulas (numpy.linalg.norm, the bounds' fields, no
code of the law) is compared with every output of :class:`LawOutput` to 1e-12 relative; and the
one-joint sample on Python floats is compared with the same sample through the compiled kernel. The
closed-form inertia extremes of single links are compared with the parameter-box grid.
"""
import dataclasses

import numpy as np
import pytest
import yaml

from benchmarks.system import with_joints
from rlfj_control.core.config import node_params
from rlfj_control.core.law import RobustLaw
from rlfj_sim.batch import gain_row, gains_of_rows

from conftest import CONFIG

RNG = np.random.default_rng(5)


def controller(tmp_path, config, n=None, **over):
    data = (with_joints(CONFIG / config, n) if n else
            yaml.safe_load((CONFIG / config).read_text()))
    path = tmp_path / 'p.yaml'
    path.write_text(yaml.safe_dump(data))
    return dict(node_params(path, 'controller'), law='robust', derivative_mode='zero', **over)


def reference(law, g, sigma, t, q, dq, qm1, dqm1, qm2, dqm2):
    """(3.1)-(3.18) for one sample, straight from the formulas; g: one run's gains (floats)."""
    b, tr = law.bounds, law.trajectory
    a, w, c = tr.amplitude, tr.omega, tr.offset
    q_d, dq_d, ddq_d = a * np.sin(w * t) + c, a * w * np.cos(w * t), -a * w ** 2 * np.sin(w * t)
    n = q.size
    if law.smooth_norms:
        s = sigma

        def ns(y):
            return np.sqrt(np.linalg.norm(y) ** 2 + s)

        def nm(y):
            return np.sqrt(np.linalg.norm(y) ** 2 + s) - np.sqrt(s)
    else:
        ns = nm = np.linalg.norm
    G = {'sin': b.g_U * np.abs(np.sin(q)), 'cos': b.g_U * np.abs(np.cos(q)),
         'const': b.g_U}[b.convention]
    e_L, de_L = q_d - q, dq_d - dq                                        # (3.1)
    r_L = g['alpha'] * e_L + de_L                                         # (3.2)
    z = [qm1 - q / b.gamma[0], qm2 - q / b.gamma[1]]                      # (3.5)
    dz = [dqm1 - dq / b.gamma[0], dqm2 - dq / b.gamma[1]]
    g2 = 0.5 * max(b.m_U, 1.0, np.max(b.j_U[0]), np.max(b.j_U[1]))        # (3.16)
    kTL = np.min(b.kbar_L[0]) + np.min(b.kbar_L[1])                       # (2.10)

    def robust(y, rho_of, eps):                                           # (3.17), (3.44)
        rs, rm = rho_of(ns), rho_of(nm)
        return y * rs ** 2 / (rm * nm(y) + eps), rs

    acc = ddq_d + g['alpha'] * de_L
    v_L, rho_L = robust(r_L, lambda N: b.m_U * N(acc) + N(G) + b.T_L_bound * np.sqrt(n),
                        g['eps_L'])
    u_L = (g['k_L'] * g2 * r_L + 2 * v_L) / kTL                           # (3.15)
    out = dict(q_d=q_d, dq_d=dq_d, e_L=e_L, de_L=de_L, r_L=r_L, u_L=u_L, rho_L=rho_L,
               gamma_2=g2, eta=[], u_eta=[], Pi=[], u_m=[], rho_eta=[], rho_pi=[])
    for i in (0, 1):
        eta = u_L / 2 - z[i]                                              # (3.7)
        v_eta, rho_e = robust(eta, lambda N: N(b.kbar_U[i] * r_L), g['eps_eta'][i])
        u_eta = g['k_eta'][i] * g2 * eta + v_eta                          # (3.15)
        Pi = u_eta - dz[i]                                                # (3.11)

        def rho_pi(N):                                                    # (3.14), (3.43)
            ddq = (N(b.kbar_U[0] * z[0]) + N(b.kbar_U[1] * z[1]) + N(G)
                   + b.T_L_bound * np.sqrt(n)) / b.m_L
            return (N(b.b_U[i] * (dqm1, dqm2)[i]) + N(b.gamma[i] * b.kbar_U[i] * z[i])
                    + b.T_m_bound * np.sqrt(n) + N(eta) + np.max(b.j_U[i] / b.gamma[i]) * ddq)
        v_pi, rho_p = robust(Pi, rho_pi, g['eps_pi'][i])
        for k, v in (('eta', eta), ('u_eta', u_eta), ('Pi', Pi), ('rho_eta', rho_e),
                     ('rho_pi', rho_p), ('u_m', g['k_pi'][i] * g2 * Pi + v_pi)):
            out[k].append(v)
    out['x_norm'] = np.linalg.norm(np.concatenate([r_L, *out['eta'], *out['Pi']]))
    return out


def assert_close(out, ref, where):
    for f in dataclasses.fields(out):
        got, want = getattr(out, f.name), ref[f.name]
        np.testing.assert_allclose(np.asarray(got, float), np.asarray(want, float),
                                   rtol=1e-12, atol=1e-300, err_msg=f'{where}: {f.name}')


def gains_of(p):
    return {'alpha': p['alpha_per_s'], 'k_L': p['k_L'], 'eps_L': p['eps_L'],
            **{k: list(p[k]) for k in ('k_eta', 'k_pi', 'eps_eta', 'eps_pi')}}


CASES = [('paper.yaml', 1, {}), ('paper.yaml', 7, {}),
         ('paper.yaml', 1, {'smooth_norms': True, 'sigma': 1e-3}),
         ('paper.yaml', 3, {'smooth_norms': True, 'gravity_convention': 'cos'}),
         ('two_link.yaml', None, {}), ('two_link.yaml', None, {'smooth_norms': True})]


@pytest.mark.parametrize('config,n,over', CASES)
def test_step_is_the_papers_formulas(tmp_path, config, n, over):
    p = controller(tmp_path, config, n, **over)
    law = RobustLaw.from_params(p)
    joints = law.nominal.n
    for k in range(40):
        scale = (1e-3, 1.0, 30.0)[k % 3]
        t = RNG.uniform(0.0, 10.0)
        state = [RNG.normal(size=joints) * scale for _ in range(6)]
        if k % 4 == 0:                     # near the trajectory: e_L a small difference
            state[0] = law.trajectory(t)[0] + 1e-6 * RNG.normal(size=joints)
        out = law.step(t, *state)
        assert_close(out, reference(law, gains_of(p), p['sigma'], t, *state),
                     f'{config} n={joints} k={k}')


def fields(out, pick=lambda x: x):
    """Every output of a LawOutput as one flat array (tuples of the two actuators joined)."""
    return {f.name: np.concatenate([np.asarray(pick(x), float).ravel() for x in
                                    (v if isinstance(v, tuple) else (v,))])
            for f in dataclasses.fields(out) for v in (getattr(out, f.name),)}


@pytest.mark.parametrize('smooth', [False, True])
def test_one_joint_floats_equal_the_array_arithmetic(tmp_path, smooth):
    """One joint and one sample run on Python floats; the same sample as a batch of one
    (arrays (1, 1)) and as candidate 0 of a batch of gains runs compiled (law_kernel.paper_step):
    equal to the bit here (the floats' ** 0.5 and the kernel's sqrt can differ in the last bit,
    about 1 argument in 1200; none of these samples meets one)."""
    p = controller(tmp_path, 'paper.yaml', 1, smooth_norms=smooth, sigma=1e-3)
    law = RobustLaw.from_params(p)
    batch = RobustLaw.from_params(p, gains_of_rows(np.array([gain_row(p), 1.1 * gain_row(p)])))
    for k in range(50):
        t = RNG.uniform(0.0, 10.0)
        state = [RNG.normal(size=1) * (1e-3, 1.0, 30.0)[k % 3] for _ in range(6)]
        one = law.step(t, *state)
        as_batch = law.step(t, *(s[None, :] for s in state))              # (1, 1)
        in_batch = batch.step(t, *(np.stack([s, s])[:, None, :] for s in state))   # (2, 1, 1)
        want = fields(one)
        for name, got in (('batch of one', fields(as_batch)),
                          ('gains batch', fields(in_batch, lambda x: np.asarray(x)[0]
                                                 if np.ndim(x) else x))):
            for f in want:
                np.testing.assert_array_equal(want[f], got[f], err_msg=f'{name}: {f}')
        assert all(type(v) is np.ndarray and v.shape == (1,) for v in
                   (one.q_d, one.dq_d, one.e_L, one.de_L, one.r_L, one.u_L, *one.eta,
                    *one.u_eta, *one.Pi, *one.u_m))
        assert all(type(v) is float for v in (one.rho_L, *one.rho_eta, *one.rho_pi,
                                              one.gamma_2, one.x_norm))


@pytest.mark.parametrize('bad', [np.inf, -np.inf, np.nan])
def test_one_joint_floats_diverged_state_gives_nan_as_the_arrays(tmp_path, bad):
    """A diverged sample (q = +/-inf or nan) is nan through the floats as through numpy, not
    an exception of math.sin."""
    law = RobustLaw.from_params(controller(tmp_path, 'paper.yaml', 1))
    state = [np.array([bad])] + [np.array([0.1]) for _ in range(5)]
    one = law.step(0.5, *state)
    with np.errstate(invalid='ignore'):
        as_batch = law.step(0.5, *(s[None, :] for s in state))
    want, got = fields(one), fields(as_batch)
    assert np.isnan(one.rho_L) and np.all(np.isnan(one.u_m[0]))
    for f in want:
        np.testing.assert_array_equal(want[f], got[f], err_msg=f)


@pytest.mark.parametrize('n', [1, 2, 3])
def test_single_link_inertia_extremes_are_the_box_grid_values(n):
    """The closed form of bounds.inertia_extremes for single links (no 3^(2n) grid) equals the
    extremes of eig M over every mass at 1 - u_m, 1, 1 + u_m and every length at 1 - u_L, 1,
    1 + u_L (here u_m != u_L), and bounds random plants of the box."""
    import itertools

    from rlfj_control.core.bounds import Box, inertia_extremes
    from rlfj_control.core.model import SingleLink

    links = SingleLink(RNG.uniform(0.5, 2.0, n), RNG.uniform(0.3, 1.5, n), 9.8)
    u_m, u_l = 0.4, 0.15
    box = Box((u_m, u_l) + (0.3,) * 6)
    m_L, m_U = inertia_extremes(links, box)
    ev = [np.linalg.eigvalsh(links.with_params(links.mass * np.array(f[:n]),
                                               links.length * np.array(f[n:])).inertia(None))
          for f in itertools.product(*([(1 - u_m, 1.0, 1 + u_m)] * n
                                       + [(1 - u_l, 1.0, 1 + u_l)] * n))]
    assert m_L == pytest.approx(min(e.min() for e in ev), rel=1e-14)
    assert m_U == pytest.approx(max(e.max() for e in ev), rel=1e-14)
    for _ in range(200):
        arm = links.with_params(links.mass * RNG.uniform(1 - u_m, 1 + u_m, n),
                                links.length * RNG.uniform(1 - u_l, 1 + u_l, n))
        e = np.linalg.eigvalsh(arm.inertia(None))
        assert m_L <= e.min() and e.max() <= m_U


def test_one_joint_floats_clip_each_actuator_as_numpy_does(tmp_path):
    """command_limit_Nm on the float path: each u_mi is the unlimited law's, clipped to its own
    [-L_i, L_i] as np.clip would, and a nan command stays nan."""
    free = RobustLaw.from_params(controller(tmp_path, 'paper.yaml', 1))
    limited = RobustLaw.from_params(controller(tmp_path, 'paper.yaml', 1))
    limited.command_limit = np.array([3.0, 0.5])
    clipped = [0, 0]
    for k in range(60):
        t = RNG.uniform(0.0, 10.0)
        state = [RNG.normal(size=1) * (1e-3, 1.0, 30.0)[k % 3] for _ in range(6)]
        a, b = free.step(t, *state), limited.step(t, *state)
        for i, lim in enumerate((3.0, 0.5)):
            assert np.array_equal(b.u_m[i], np.clip(a.u_m[i], -lim, lim))
            clipped[i] += int(abs(a.u_m[i][0]) > lim)
    assert min(clipped) > 0
    nan = limited.step(0.5, np.array([np.nan]), *[np.array([0.1])] * 5)
    assert np.isnan(nan.u_m[0][0]) and np.isnan(nan.u_m[1][0])
