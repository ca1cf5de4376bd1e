"""The model (2.1)-(2.4) and the plant's integration (no ROS)."""
import numpy as np
import pytest

from rlfj_control.core.config import node_params
from rlfj_control.core.model import initial_state, model_from_params
from rlfj_sim.plant import Disturbances, FaultAction, Plant

from conftest import CONFIG


@pytest.fixture
def plant_params():
    return node_params(CONFIG / 'paper.yaml', 'plant')


def energy(model, x):
    """Kinetic + spring + gravity energy (sin convention: P = -m g L cos q)."""
    q, dq, qm1, dqm1, qm2, dqm2 = x.reshape(6, model.n)
    links, a1, a2 = model.links, model.act1, model.act2
    kinetic = 0.5 * dq @ links.inertia(q) @ dq + 0.5 * (a1.J @ dqm1 ** 2 + a2.J @ dqm2 ** 2)
    spring = 0.5 * (a1.K @ (a1.gamma * qm1 - q) ** 2 + a2.K @ (a2.gamma * qm2 - q) ** 2)
    gravity = -np.sum(links.mass * links.gravity * links.length * np.cos(q))
    return kinetic + spring + gravity


def test_undamped_unforced_plant_conserves_energy(plant_params):
    p = dict(plant_params, B1_Nms_per_rad=[0.0], B2_Nms_per_rad=[0.0], gear_ratio_2=[2.0])
    model = model_from_params(p)
    x0 = initial_state(model, [0.3], [0.5]) + np.array([0, 0, 0.2, -0.1, 0.4, 0.3])
    plant = Plant(model, 1e-3, 1, [50, 50], Disturbances(0, 0, 0, 0), x0)
    e0 = energy(model, plant.x)
    for _ in range(5000):
        plant.step(np.zeros(1), np.zeros(1))
    assert abs(energy(model, plant.x) - e0) < 1e-8 * abs(e0) + 1e-9
    assert np.max(np.abs(plant.x - x0)) > 0.1          # it did move


def test_static_equilibrium_holds_under_matching_torques(plant_params):
    """Windup z_i with K_bar_1 z_1 + K_bar_2 z_2 = G(q) and u_i = Gamma_i K_bar_i z_i (2.2)."""
    model = model_from_params(plant_params)
    q = np.array([1.0])
    g = model.links.gravity_torque(q)
    z = g / (model.act1.K_bar + model.act2.K_bar)
    x = np.concatenate((q, [0.0], q + z, [0.0], q + z, [0.0]))
    u1, u2 = model.act1.gamma * model.act1.K_bar * z, model.act2.gamma * model.act2.K_bar * z
    dx = model.derivative(x, u1, u2, np.zeros(1), np.zeros(1), np.zeros(1))
    assert np.max(np.abs(dx)) < 1e-12
    dx = model.derivative(x, u1 * 0, u2, np.zeros(1), np.zeros(1), np.zeros(1))
    assert dx[3] < 0   # without actuator 1's torque its rotor is pulled back by the spring


def test_torque_limit_and_failure_are_applied(plant_params):
    plant = Plant.from_params(plant_params)
    plant.step(np.array([1e4]), np.array([-7.0]))
    assert plant.applied[0][0] == 50.0 and plant.applied[1][0] == -7.0
    plant.request_fault(FaultAction(0.0025, 0, 2, True, 'test'))
    for _ in range(2):
        assert plant.apply_due_faults() == []
        plant.step(np.array([1.0]), np.array([1.0]))
    applied = plant.apply_due_faults()       # t = 3 ms: first sample at or after 2.5 ms
    assert [(a.at_time, a.actuator, a.failed) for a in applied] == [(0.003, 2, True)]
    plant.step(np.array([1.0]), np.array([1.0]))
    assert plant.applied[1][0] == 0.0 and plant.applied[0][0] == 1.0


def test_failed_rotor_turns_freely(plant_params):
    """Power loss, not a brake: with zero torque the failed rotor still follows its spring."""
    plant = Plant.from_params(plant_params)
    plant.request_fault(FaultAction(0.0, 0, 2, True))
    plant.apply_due_faults()
    dqm2_0 = plant.blocks()[5].copy()
    for _ in range(200):
        plant.step(np.array([0.0]), np.array([30.0]))
    assert abs(plant.blocks()[5][0] - dqm2_0[0]) > 1e-3


def test_start_at_puts_the_plant_at_a_time_and_state_with_an_actuator_failed(plant_params):
    plant = Plant.from_params(plant_params)
    x0 = np.array([1.2, 0.3, 1.5, 0.0, 1.6, 0.1])
    plant.start_at(3.0, x0, failed=(2,))
    assert plant.t == 3.0 and plant.blocks()[0][0] == 1.2
    x0[0] = 0.0                                   # the plant holds its own copy
    plant.step(np.array([5.0]), np.array([5.0]))
    assert plant.t == 3.001 and plant.blocks()[0][0] > 1.2
    assert plant.applied[0][0] == 5.0 and plant.applied[1][0] == 0.0


def test_time_is_k_dt_without_drift(plant_params):
    plant = Plant.from_params(plant_params)
    for _ in range(3000):
        plant.step(np.zeros(1), np.zeros(1))
    assert plant.t == 3.0


@pytest.mark.parametrize('convention', ['sin', 'cos'])
def test_one_plant_on_floats_steps_as_the_array_path_bit_for_bit(plant_params, convention):
    """A single plant of one joint steps on Python floats (Plant._float_model); a batch of one
    (the arrays the batch simulator uses) gives the same states to the last bit, with
    disturbances, gear ratio 2, substeps, saturated commands and a failed actuator."""
    p = dict(plant_params, gravity_convention=convention, gear_ratio_2=[2.0], substeps=3,
             J1_kgm2=[0.7], K2_Nm_per_rad=[13.0])
    one, batch = Plant.from_params(p), Plant.from_params(p, (1,))
    assert one._float_model is not None and batch._float_model is None
    rng = np.random.default_rng(3)
    for k in range(400):
        if k == 200:
            for pl in (one, batch):
                pl.request_fault(FaultAction(pl.t, 0, 2, True))
                pl.apply_due_faults()
        u1, u2 = rng.uniform(-80, 80, size=(2, 1))
        one.step(u1, u2)
        batch.step(u1, u2)
        np.testing.assert_array_equal(one.x, batch.x[0])
        np.testing.assert_array_equal(np.stack(one.applied), np.stack(batch.applied))
    assert one.applied[1][0] == 0.0 and abs(one.applied[0][0]) <= 50.0
