"""The smooth |Y| of rho_L's link residual (parameter regressor_sigma, bounds.link_residual):
an upper bound for every sigma_Y, whose curvature where an entry of Y crosses 0 is
1/sqrt(sigma_Y), and what that curvature does to the commands when the law differentiates
rho_L twice (u_L_ddot inside u_m (3.14))."""
import numpy as np
import pytest

from rlfj_control.core import bounds as bnd
from rlfj_control.core.config import node_params
from rlfj_control.core.law import make_law
from rlfj_control.core.model import model_from_params
from rlfj_sim.check_issue3 import corner_plants, without_torque_limit
from rlfj_sim.offline import lockstep, paper_failure, setup

from conftest import CONFIG

RNG = np.random.default_rng(7)
PP = node_params(CONFIG / 'robust.yaml', 'plant')
#: robust.yaml without its link-length measurement (the spike was found and measured there)
# the paper's split (3.7) before the failure: the spike below was measured with it (robust.yaml's
# load_split 'torque' keeps this corner's soft actuator 1 away from the crossing: 65 N m)
CP = dict(node_params(CONFIG / 'robust.yaml', 'controller'), identify_link_length=False,
          load_split='windup')


def test_the_smooth_abs_bounds_the_residual_and_its_curvature_is_one_over_root_sigma_Y():
    nominal = model_from_params(CP)
    rb = bnd.residual_bounds(nominal, bnd.Box.of(0.5), 0.1, 0.1)
    links = nominal.links
    for _ in range(100):                  # an upper bound of the true residual for any sigma_Y
        f = RNG.uniform(0.5, 1.5, size=2)
        true = links.with_params(links.mass * f[0], links.length * f[1])
        q, dq, v, a = (RNG.normal(size=(1, 1)) * 3 for _ in range(4))
        res = np.linalg.norm(true.mv_b(q, dq, v, a) - links.mv_b(q, dq, v, a))
        for sigma_Y in (1e-6, 1e-2, 1.0, 25.0):
            assert res <= bnd.link_residual(links, rb, q, dq, v, a, 1e-2, sigma_Y)[0]
    # d^2 rho / da^2 at a = 0 (q = pi / 2): delta_M / sqrt(sigma_Y), to the outer norm's factor
    q = dq = v = np.full((1, 1), np.pi / 2)
    step = 1e-3
    delta_M = rb.delta_theta[0]
    curv = {}
    for sigma_Y in (1e-2, 1.0):
        r = [bnd.link_residual(links, rb, q, dq, v, np.full((1, 1), x), 1e-2, sigma_Y)[0]
             for x in (-step, 0.0, step)]
        curv[sigma_Y] = (r[0] - 2.0 * r[1] + r[2]) / step ** 2
        assert curv[sigma_Y] == pytest.approx(delta_M / np.sqrt(sigma_Y), rel=1e-2)
    assert (bnd.link_residual(links, rb, q, dq, v, q * 0.0, 1e-2)[0]           # default: sigma
            == bnd.link_residual(links, rb, q, dq, v, q * 0.0, 1e-2, 1e-2)[0])


def test_regressor_sigma_0_is_sigma_bit_for_bit():
    """The default keeps every config that does not set it (tuned.yaml, paper.yaml, ...)."""
    tuned = node_params(CONFIG / 'tuned.yaml', 'controller')
    assert tuned['regressor_sigma'] == 0.0
    a, b = make_law(tuned), make_law(dict(tuned, regressor_sigma=tuned['sigma']))
    state = [np.array([x]) for x in (1.6, 0.9, 1.7, 0.8, 1.65, 0.85)]
    for t in (0.0, 0.001, 0.002):
        oa, ob = a.step(t, *state), b.step(t, *state)
        assert [float(u[0]) for u in oa.u_m] == [float(u[0]) for u in ob.u_m]


def _largest_u_m1_after_the_failure(cp) -> float:
    """corner++-----+ (link mass and length x1.5, actuator 1 soft, actuator 2 stiff) without any
    torque limit, actuator 2 failing at 3 s: the largest |u_m1| over [3, 4.1] s."""
    pp, cp = without_torque_limit(PP, cp)
    plant = dict((name, p) for name, p, _ in corner_plants(pp, bnd.Box.from_params(cp)))[
        'corner++-----+']
    sim, law, _ = setup(dict(plant, duration_s=4.1), cp, paper_failure(pp['joints']))
    peak = [0.0]

    def observe(k, p, out):
        if p.t >= 3.0:
            peak[0] = max(peak[0], abs(float(out.u_m[0][0])))
    lockstep(sim, law, 4100, observe)
    return peak[0]


def test_robust_yaml_smooths_rho_L_so_the_failure_sends_no_kilo_newton_metre_spike():
    """With regressor_sigma 0 (sigma 1e-2: curvature 10 where a = ddq_d + alpha de_L crosses
    0) the law's u_L_ddot turns that crossing into a spike of thousands of N m at 4.03 s; with
    robust.yaml's 1 (rad/s^2)^2 the largest command stays below 1000 N m."""
    assert CP['regressor_sigma'] == 1.0
    assert _largest_u_m1_after_the_failure(dict(CP, regressor_sigma=0.0)) > 3000.0
    assert _largest_u_m1_after_the_failure(CP) < 1000.0
