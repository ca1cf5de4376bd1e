"""Parameter specifications: the one place each parameter is defined.

Every parameter of every node is declared here once, with its type, unit, default and
rule. The ROS nodes declare their parameters from these specs (with descriptors), the
offline simulator and the tests load YAML files through :func:`validate`, and the
README's parameter tables are generated from them (``python -m rlfj_control.core.params``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

from .shares import SPLITS


class ParameterError(ValueError):
    """A parameter value broke the rule of its spec; the message names both."""


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: name, type, unit, default and the rule a value must keep.

    ``kind`` is one of ``'double'``, ``'integer'``, ``'bool'``, ``'string'``,
    ``'double_array'``, ``'string_array'``. ``length`` constrains arrays: ``'joints'``
    (one entry per joint), ``'actuators'`` (one per actuator, i = 1, 2), an int, or None.
    """

    name: str
    kind: str
    default: Any
    unit: str
    description: str
    minimum: float | None = None
    maximum: float | None = None
    min_exclusive: bool = False
    choices: tuple[str, ...] = field(default=())
    length: str | int | None = None
    # a rule of the whole value beyond the above: its text, and a function that raises
    # ParameterError (naming the parameter and the rule) for a value that breaks it
    extra_rule: str = ''
    check: Callable[[Any], None] | None = field(default=None, compare=False)
    # a rule against the other parameters of the set (its text is extra_rule): a function of
    # (this value, the whole validated set) that is True where the rule holds
    needs: Callable[[Any, Mapping], bool] | None = field(default=None, compare=False)

    def rule(self) -> str:
        """Human-readable rule, as quoted in errors and docs."""
        parts = []
        if self.minimum is not None:
            parts.append(f"{'>' if self.min_exclusive else '>='} {self.minimum:g}")
        if self.maximum is not None:
            parts.append(f'<= {self.maximum:g}')
        if self.choices:
            parts.append(('each ' if self.kind.endswith('array') else '')
                         + 'one of ' + ', '.join(self.choices))
        if self.length == 'joints':
            parts.append('one entry per joint')
        elif self.length == 'actuators':
            parts.append('two entries (actuator 1, actuator 2)')
        elif isinstance(self.length, int):
            parts.append(f'{self.length} entries')
        if self.kind.endswith('array') and self.length is None:
            parts.append('non-empty')
        if self.extra_rule:
            parts.append(self.extra_rule)
        return ', '.join(parts) if parts else 'any'


def _check_number(spec: ParamSpec, x: Any, where: str) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        raise ParameterError(f"parameter '{spec.name}'{where}: expected a number, got {x!r}")
    x = float(x)
    if not math.isfinite(x):
        raise ParameterError(f"parameter '{spec.name}'{where}: must be finite, got {x!r}")
    if spec.minimum is not None:
        bad = x <= spec.minimum if spec.min_exclusive else x < spec.minimum
        if bad:
            raise ParameterError(
                f"parameter '{spec.name}'{where} = {x:g} breaks the rule: {spec.rule()}")
    if spec.maximum is not None and x > spec.maximum:
        raise ParameterError(
            f"parameter '{spec.name}'{where} = {x:g} breaks the rule: {spec.rule()}")
    return x


def check_value(spec: ParamSpec, value: Any, n_joints: int | None = None) -> Any:
    """Return ``value`` converted to the spec's type, or raise :class:`ParameterError`."""
    kind = spec.kind
    if kind == 'double':
        return _check_number(spec, value, '')
    if kind == 'integer':
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParameterError(f"parameter '{spec.name}': expected an integer, got {value!r}")
        _check_number(spec, value, '')
        return int(value)
    if kind == 'bool':
        if not isinstance(value, bool):
            raise ParameterError(f"parameter '{spec.name}': expected true or false, got {value!r}")
        return value
    if kind == 'string':
        if not isinstance(value, str):
            raise ParameterError(f"parameter '{spec.name}': expected a string, got {value!r}")
        if spec.choices and value not in spec.choices:
            raise ParameterError(
                f"parameter '{spec.name}' = {value!r} breaks the rule: {spec.rule()}")
        return value
    if kind in ('double_array', 'string_array'):
        if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
            raise ParameterError(f"parameter '{spec.name}': expected a list, got {value!r}")
        values = list(value)
        want = {'joints': n_joints, 'actuators': 2}.get(spec.length, spec.length) \
            if isinstance(spec.length, str) else spec.length
        if want is not None and len(values) != want:
            raise ParameterError(
                f"parameter '{spec.name}' has {len(values)} entries, the rule is: {spec.rule()}"
                + (f' ({want})' if spec.length == 'joints' else ''))
        if not values:
            raise ParameterError(f"parameter '{spec.name}' is empty, the rule is: {spec.rule()}")
        if kind == 'double_array':
            out = [_check_number(spec, x, f'[{i}]') for i, x in enumerate(values)]
            if spec.check is not None:
                spec.check(out)
            return out
        for i, x in enumerate(values):
            if not isinstance(x, str) or not x:
                raise ParameterError(
                    f"parameter '{spec.name}'[{i}]: expected a non-empty string, got {x!r}")
            if spec.choices and x not in spec.choices:
                raise ParameterError(
                    f"parameter '{spec.name}'[{i}] = {x!r} breaks the rule: {spec.rule()}")
        if len(set(values)) != len(values):
            raise ParameterError(f"parameter '{spec.name}': entries must be unique, got {values}")
        return values
    raise AssertionError(f'unknown parameter kind {kind!r}')


def validate(specs: Sequence[ParamSpec], values: Mapping[str, Any],
             section: str = '') -> dict[str, Any]:
    """Check a whole parameter set against ``specs``; fill in defaults.

    Unknown names are refused (a typo in a YAML file must not pass silently). Arrays with
    one entry per joint are checked against the length of ``joints``.
    """
    by_name = {s.name: s for s in specs}
    unknown = sorted(set(values) - set(by_name))
    if unknown:
        where = f' in {section}' if section else ''
        raise ParameterError(f"unknown parameter(s){where}: {', '.join(unknown)}; "
                             f"known: {', '.join(sorted(by_name))}")
    out: dict[str, Any] = {}
    joints_spec = by_name.get('joints')
    n_joints = None
    if joints_spec is not None:
        out['joints'] = check_value(joints_spec, values.get('joints', joints_spec.default))
        n_joints = len(out['joints'])
    for spec in specs:
        if spec.name == 'joints':
            continue
        out[spec.name] = check_value(spec, values.get(spec.name, spec.default), n_joints)
    for spec in specs:
        if spec.needs is not None and not spec.needs(out[spec.name], out):
            raise ParameterError(f"parameter '{spec.name}' = {out[spec.name]!r} breaks the "
                                 f'rule: {spec.rule()}')
    return out


def _per_actuator(name: str, default: float, unit: str, description: str,
                  positive: bool) -> tuple[ParamSpec, ParamSpec]:
    """The same per-joint parameter for actuator 1 and actuator 2 ('{i}' is replaced)."""
    return tuple(ParamSpec(name.format(i=i), 'double_array', [default], unit,
                           description.format(i=i) + ' One entry per joint.',
                           minimum=0.0, min_exclusive=positive, length='joints')
                 for i in (1, 2))


PI_2 = math.pi / 2


def _snap_ends_at_rest(values) -> None:
    """Rule of startup_snap: a plan that ends at rest (raises ParameterError otherwise)."""
    from .startup import snap_plan
    snap_plan(values)


#: The default snap profile of startup_shape 'snap' (rlfj_control.tuning.startup_plan on
#: config/robust.yaml: Section V box, startup_s 1.3 s, 40 knots).
STARTUP_SNAP = (
    -68.8986, -67.4843, -64.5733, -61.1632, -55.7677, -49.6624, -42.8605, -34.2159, 38.5353,
    72.292, 74.5564, 76.0335, 76.6454, 76.1204, 74.9426, 72.4742, 68.7034, 64.6058, 59.6906,
    -8.36019, -49.234, -53.1366, -56.1089, -58.2018, -59.5087, -60.0742, -59.9146, -58.6517,
    -17.5343, 16.4381, 16.4138, 16.5816, 16.9942, 17.6341, 18.4589, 19.3269, 19.8354,
    5.48783, -10.8687, 0.0)

#: The plans by link length of identify_link_length (``python -m rlfj_control.tuning.startup_plan
#: --by-length 1.25,1.5`` on config/robust.yaml: the box with the length known, 40 knots), one
#: row per entry of LENGTH_PLAN_LENGTHS [m].
LENGTH_PLAN_LENGTHS = (1.25, 1.5)
LENGTH_PLAN_SNAPS = (
    (-63.4267, -61.2432, -58.3849, -55.4575, -51.7091, -45.5679, -38.6495, -31.0021, -19.8307,
     67.4217, 69.6548, 71.2913, 72.1897, 72.253, 71.41, 69.7119, 65.8448, 61.4956, 56.8892,
     52.2814, -11.332, -45.8293, -50.346, -53.6947, -56.0006, -57.0453, -56.449, -55.7546,
     -54.0468, -15.5966, -14.7397, 13.2517, 20.4527, 21.038, 21.7457, 22.4538, 23.0166, 23.023,
     -11.0322, 0.0),
    (-63.0399, -61.3568, -58.7043, -55.6294, -50.7636, -45.2599, -38.651, -30.8891, -16.0065,
     65.4811, 68.1332, 70.1024, 71.2061, 71.172, 70.4758, 69.1524, 65.8123, 62.1133, 57.939,
     53.16, -16.5401, -44.7186, -48.6287, -51.6518, -53.8609, -55.3023, -55.9951, -55.7979,
     -54.6952, -12.8164, -12.18, 14.6016, 17.0299, 17.7266, 18.6118, 19.5183, 20.2687, 20.5208,
     -2.05764, 0.0),
)

#: Where in the box the model's link mass lies on the laws rebuilt at LENGTH_PLAN_LENGTHS (box
#: half-widths, parameter length_plan_mass_positions): heavier than the box's heaviest link.
#: Measured with check_issue3 (docs/design.md section 4, "The model's mass on a long link").
LENGTH_PLAN_MASS_POSITIONS = (1.5, 1.5)
#: The largest model_mass_position (a model mass of 1 + 3 u times link_mass_kg); -1 the least.
MASS_POSITION_MAX = 3.0


def _length_rows_end_at_rest(values, p) -> bool:
    """Rule of length_plan_snaps: one row of len(startup_snap) per length, each a plan that
    ends at rest."""
    from .startup import snap_plan
    n, k = len(p['startup_snap']), len(p['length_plan_lengths_m'])
    if len(values) != n * k:
        return False
    try:
        for r in range(k):
            snap_plan(values[r * n:(r + 1) * n])
    except ParameterError:
        return False
    return True


def _identifies(p) -> bool:
    return p['identify_link_length']


#: The model parameters that may be uncertain (Section V: "the model parameters", +/-50 %): link
#: mass and length, J_i, B_i, K_i. Gear ratios and gravity are taken as known.
UNCERTAIN = ('link_mass_kg', 'link_length_m', 'J1_kgm2', 'J2_kgm2', 'B1_Nms_per_rad',
             'B2_Nms_per_rad', 'K1_Nm_per_rad', 'K2_Nm_per_rad')

# --- The RLFJ model (2.1)-(2.3): the plant's truth and the controller's nominal model. ---
MODEL_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('joints', 'string_array', ['joint1'], '-',
              'Joint names, in the order of every per-joint array.'),
    ParamSpec('model', 'string', 'single_link', '-',
              "Link dynamics: 'single_link' (Section V: M = m L^2, V_m = 0, G = m g L sin q "
              "or cos q); 'two_link' (planar arm, point masses at the link tips, full M(q), "
              "V_m(q, dq), G(q); exactly two joints).", choices=('single_link', 'two_link')),
    ParamSpec('link_mass_kg', 'double_array', [1.0], 'kg',
              'Link mass M of (5.1) (point mass at the link tip).',
              minimum=0.0, min_exclusive=True, length='joints'),
    ParamSpec('link_length_m', 'double_array', [1.0], 'm', 'Link length L of (5.1).',
              minimum=0.0, min_exclusive=True, length='joints'),
    ParamSpec('gravity_mps2', 'double', 9.8, 'm/s^2', 'Gravity G of (5.1).', minimum=0.0),
    ParamSpec('gravity_convention', 'string', 'sin', '-',
              "Gravity torque of the single link: 'sin' (G(q) = m g L sin q, q = 0 hanging "
              "down, q = pi/2 horizontal) or 'cos' (G(q) = m g L cos q). The paper does not say.",
              choices=('sin', 'cos')),
    *_per_actuator('J{i}_kgm2', 1.0, 'kg m^2', 'Rotor inertia J_{i} of actuator {i} (2.2)-(2.3).',
                   positive=True),
    *_per_actuator('B{i}_Nms_per_rad', 1.0, 'N m s/rad',
                   'Rotor damping B_{i} of actuator {i} (2.2)-(2.3).', positive=False),
    *_per_actuator('K{i}_Nm_per_rad', 10.0, 'N m/rad',
                   'Transmission stiffness K_{i} of actuator {i} (2.1).', positive=True),
    *_per_actuator('gear_ratio_{i}', 1.0, '-',
                   'Gear ratio Gamma_{i} of actuator {i} (2.1); K_bar_{i} = K_{i} Gamma_{i} (2.4).',
                   positive=True),
)

# --- Plant simulator node (rlfj_sim.nodes.plant). ---
PLANT_PARAMS: tuple[ParamSpec, ...] = MODEL_PARAMS + (
    ParamSpec('mode', 'string', 'lockstep', '-',
              "Timing: 'lockstep' (time advances when the command answering the current state "
              "has arrived) or 'realtime' (wall-clock timer at 1/dt_s).",
              choices=('lockstep', 'realtime')),
    ParamSpec('dt_s', 'double', 0.001, 's',
              'Sample period: one state published and one command held (ZOH) per step.',
              minimum=1e-6, maximum=1.0),
    ParamSpec('substeps', 'integer', 1, '-',
              'RK4 integration steps per sample period.', minimum=1, maximum=1000),
    ParamSpec('duration_s', 'double', 10.0, 's',
              'Simulated time to run, then stop and exit; 0 runs until shut down.', minimum=0.0),
    ParamSpec('torque_limit_Nm', 'double_array', [50.0, 50.0], 'N m',
              'Torque limit of actuators 1 and 2: applied torque is clipped to +/- this.',
              minimum=0.0, min_exclusive=True, length='actuators'),
    ParamSpec('T_L_amplitude_Nm', 'double', 0.1, 'N m',
              'Link disturbance T_L = a sin(w t) of (5.3), on every joint.', minimum=0.0),
    ParamSpec('T_L_frequency_rad_s', 'double', 10.0, 'rad/s', 'Frequency w of T_L (5.3).',
              minimum=0.0),
    ParamSpec('T_m_amplitude_Nm', 'double', 0.1, 'N m',
              'Actuator disturbance T_mi = a sin(w t) of (5.3), on every actuator.', minimum=0.0),
    ParamSpec('T_m_frequency_rad_s', 'double', 10.0, 'rad/s', 'Frequency w of T_mi (5.3).',
              minimum=0.0),
    ParamSpec('q0_rad', 'double_array', [PI_2], 'rad',
              'Initial link position; the rotors start at zero windup, q_mi = q / Gamma_i.',
              length='joints'),
    ParamSpec('dq0_rad_s', 'double_array', [1.0], 'rad/s',
              'Initial link velocity; the rotors start at dq_mi = dq / Gamma_i.',
              length='joints'),
    ParamSpec('start_subscribers', 'integer', 1, '-',
              'Matched subscribers /joint_states and /motor_states must have (and /clock one '
              'fewer: the controller does not take it) before sample 0 is published: 1 is the '
              'controller; bringup sets 2 (controller and recorder).', minimum=0, maximum=64),
    ParamSpec('start_fault_publishers', 'integer', 0, '-',
              'Matched publishers /fault_requests must have before sample 0 is published, so '
              'that requests made before the plant started (transient local) are in: bringup '
              'sets 1 (the fault injector).', minimum=0, maximum=64),
    ParamSpec('command_timeout_s', 'double', 0.1, 's',
              "Realtime: when no command has arrived for this long (wall clock), apply zero "
              "torque until one does (a crashed or hung controller must not leave its last "
              "torque on the actuators); reported in the log and on /diagnostics. 0: hold the "
              "last command forever. Lockstep waits for every command and never times out.",
              minimum=0.0),
)

# --- Robust controller node (rlfj_control.nodes.controller). ---
CONTROLLER_PARAMS: tuple[ParamSpec, ...] = MODEL_PARAMS + (
    ParamSpec('law', 'string', 'robust', '-',
              "Control law: 'robust', the paper's (3.15)-(3.17); 'pd_gravity', the baseline: "
              "nominal gravity compensation plus PD on the motor angle referred to the link "
              "towards q_d + K_bar_T^-1 G(q_d), split equally between the actuators.",
              choices=('robust', 'pd_gravity')),
    ParamSpec('pd_kp', 'double_array', [400.0], 'N m/rad',
              "Baseline 'pd_gravity': proportional gain on the motor-angle error.", minimum=0.0,
              length='joints'),
    ParamSpec('pd_kd', 'double_array', [40.0], 'N m s/rad',
              "Baseline 'pd_gravity': derivative gain on the motor-velocity error.", minimum=0.0,
              length='joints'),
    ParamSpec('derivative_mode', 'string', 'zero', '-',
              "How u_L_dot and u_eta_dot enter (3.10), (3.14): 'zero' is the paper's "
              "simulation shortcut (Section V); 'model' computes them from the measured states "
              "and the nominal-model link acceleration (3.42), with nominal feedforward at each "
              "level and the rho's bounding only the residual (docs/design.md); 'corrected' as "
              "'model' with the model acceleration corrected by the measured residual (backward "
              "difference of the sampled link velocity).",
              choices=('zero', 'model', 'corrected')),
    ParamSpec('startup_shape', 'string', 'psi', '-',
              "'model' mode: shape of the start-up reference e_s. 'psi': a cubic matched to "
              "the start times the cutoff psi (docs/design.md); 'snap': the a0 (initial error "
              "acceleration) part from the snap profile startup_snap (core/startup.py).",
              choices=('psi', 'snap')),
    ParamSpec('startup_snap', 'double_array', list(STARTUP_SNAP), '-',
              "startup_shape 'snap': the snap profile E'''' of the plan per unit a0, at equally "
              'spaced knots of the normalised start-up time [0, 1]. Default: designed by LP '
              'over the Section V box at startup_s 1.3 s (python -m '
              'rlfj_control.tuning.startup_plan).',
              extra_rule='the plan ends at rest (core/startup.py)', check=_snap_ends_at_rest),
    ParamSpec('identify_link_length', 'bool', False, '-',
              "Link length from the first fall (core/length_id.py): at the start-up's plan "
              "(the second sample) L_hat = -g f(q) / ddq (f = sin or cos) from the measured "
              'acceleration, if the windup is near zero; where the plans by length '
              '(link_length_m with startup_snap, length_plan_lengths_m with '
              'length_plan_snaps) cover L_hat, the model, bounds, anti-windup copy and start-up '
              'plan are rebuilt on it (the plan interpolated in the length); otherwise the '
              'config stays as it is.',
              extra_rule="true needs derivative_mode 'corrected', startup_shape 'snap' and "
                         "model 'single_link' with one joint",
              needs=lambda v, p: not v or (p['derivative_mode'] == 'corrected'
                                           and p['startup_shape'] == 'snap'
                                           and p['model'] == 'single_link'
                                           and len(p['joints']) == 1)),
    ParamSpec('length_plan_lengths_m', 'double_array', list(LENGTH_PLAN_LENGTHS), 'm',
              'identify_link_length: the link lengths of the plans in length_plan_snaps '
              '(link_length_m has startup_snap). Default: 1.25 and 1.5 m, the longer half of '
              'the Section V box.',
              minimum=0.0, min_exclusive=True,
              extra_rule='with identify_link_length: distinct, none equal to link_length_m',
              needs=lambda v, p: not _identifies(p) or (len(set(v)) == len(v)
                                                        and p['link_length_m'][0] not in v)),
    ParamSpec('length_plan_snaps', 'double_array', [x for row in LENGTH_PLAN_SNAPS for x in row],
              '-',
              'identify_link_length: the snap profiles (as startup_snap) of the lengths of '
              'length_plan_lengths_m, one row after the other. Default: designed by LP over the '
              'Section V box with the length known (python -m rlfj_control.tuning.startup_plan '
              '--by-length 1.25,1.5).',
              extra_rule='with identify_link_length: len(startup_snap) entries per length, '
                         'each row a plan that ends at rest (core/startup.py)',
              needs=lambda v, p: not _identifies(p) or _length_rows_end_at_rest(v, p)),
    ParamSpec('length_plan_mass_positions', 'double_array', list(LENGTH_PLAN_MASS_POSITIONS),
              'box half-widths',
              "identify_link_length: where in the box the model's link mass lies on a law "
              'rebuilt at each length of length_plan_lengths_m, as model_mass_position (the '
              'config has model_mass_position at link_length_m; interpolated in the length as '
              'the plans are). Default: +1.5 (1.75 x link_mass_kg at +/-50 %, heavier than '
              'every link of the box) at 1.25 and 1.5 m, where the plants that miss the '
              'start-up figure are the heavy ones (docs/design.md section 4).',
              minimum=-1.0, maximum=MASS_POSITION_MAX,
              extra_rule='with identify_link_length: one entry per length of '
                         'length_plan_lengths_m',
              needs=lambda v, p: not _identifies(p) or len(v) == len(p['length_plan_lengths_m'])),
    ParamSpec('startup_s', 'double', 0.0, 's',
              "'model' mode: start-up time T: the law tracks q_d - e_s(t), e_s matching the "
              "measured error, its rate and the model error acceleration at the first sample and "
              "reaching zero (C^4) at T (docs/design.md); 0: q_d from the first sample.",
              minimum=0.0),
    ParamSpec('feedforward_error_terms', 'bool', True, '-',
              "'model' mode: the nominal feedforward of u_L is the whole nominal w_L (3.4), "
              "M_hat (ddq_d + alpha de_L) + V_m_hat (dq_d + alpha e_L) + G_hat (true), or only "
              "its desired-trajectory part M_hat ddq_d + V_m_hat dq_d + G_hat (false; the "
              "alpha terms are then bounded in rho_L).", ),
    ParamSpec('windup_limit_rad', 'double', 0.0, 'rad',
              "'model' mode: smooth limit on the windup demand 1/2 u_L (limited virtual "
              "control); 0: none.", minimum=0.0),
    ParamSpec('windup_rate_limit_rad_s', 'double', 0.0, 'rad/s',
              "'model' mode: smooth limit on the windup-rate command u_eta_i (limited virtual "
              "control); 0: none.", minimum=0.0),
    ParamSpec('command_limit_Nm', 'double_array', [0.0, 0.0], 'N m',
              'Largest |u_m1|, |u_m2| the controller commands (the actuators\' rating); larger '
              'commands are clipped, also for an actuator that failed unnoticed; 0: no clip.',
              minimum=0.0, length='actuators'),
    ParamSpec('anti_windup', 'bool', False, '-',
              "'model'/'corrected' mode: model-recovery anti-windup at the command limit "
              '(core/anti_windup.py): the torque the limit takes away drives a copy of the '
              'model (with the heaviest link of the box), whose state the law is fed on top of '
              'the measured one, so that its errors do not wind up; an actuator found not '
              'delivering its command (core/actuator_check.py) adds no deficit.',
              extra_rule='true needs command_limit_Nm > 0 for both actuators',
              needs=lambda v, p: not v or all(x > 0.0 for x in p['command_limit_Nm'])),
    ParamSpec('failure_share_s', 'double', 0.0, 's',
              "'model'/'corrected' mode: once the law's actuator check (core/actuator_check.py, "
              'run with anti_windup or with this > 0) finds an actuator not delivering, the '
              'shares s_i of eta_i = 1/2 s_i u_L - z_i (3.7) of the actuators left move over '
              'this time to carry its share (s_i = K_bar_hat_T / their K_bar_hat sum), and back '
              "to 1 when it delivers again (core/shares.py); 0: the paper's fixed split s_i = 1.",
              minimum=0.0),
    ParamSpec('load_split', 'string', 'windup', '-',
              "'model'/'corrected' mode: how the actuators of a joint share the link's load. "
              "'windup': the paper's split (3.7), z_1 ~ z_2, so the torques K_bar_i z_i (4.2) "
              "are in proportion to the springs (Section IV). 'torque': the motor equations "
              '(2.2)-(2.3) fitted over the start-up (startup_s, core/motor_fit.py) give each '
              "spring's stiffness, and the shares s_i of (3.7) then move over failure_share_s "
              "to the ones of equal torques (core/shares.py). 'travel': fitted the same way, "
              'the shares then give torques in inverse proportion to the springs, so that the '
              'actuator left after either one fails has the same windup to add (core/shares.py). '
              "A failed actuator's share still goes to the other. Where the fit still says "
              'less than the box at the end of the start-up (its error bound from T_m_bound '
              'wider than u_K K_bar_hat_i), it goes on until it does, for at most MAX_WINDOWS '
              'windows (core/motor_fit.py); a '
              "joint whose actuator failed in the window, or whose fit never narrows, keeps the "
              "model's springs. The log says what was fitted, over how long, or why not.",
              choices=tuple(SPLITS),
              extra_rule="'torque' and 'travel' need failure_share_s > 0 and startup_s > 0",
              needs=lambda v, p: v == 'windup' or (p['failure_share_s'] > 0.0
                                                   and p['startup_s'] > 0.0)),
    ParamSpec('change_fade_s', 'double', 0.1, 's',
              'Bumpless run-time parameter change: the step the new parameters make in u_m at '
              'the sample of the change fades out over this time (core/transfer.py); changes '
              'closer than this superpose, each fading on its own clock; 0: the new commands '
              'at once.', minimum=0.0),
    ParamSpec('model_change_ramp_s', 'double', 1.0, 's',
              "'model' mode: a run-time change of the model (link, actuator and gravity "
              'parameters) reaches the law in equal steps every 10 ms over this time, each '
              "step faded by change_fade_s; 'model' mode trusts its model, and one step of 2 % "
              "in the link mass moved tuned.yaml's u_m by 48.8 N m, 100 steps over 1 s by "
              "0.65 N m (core/transfer.py); 0: at once. 'corrected' mode measures the model's "
              'error and takes a change at once.', minimum=0.0),
    ParamSpec('robust_slope_max', 'double_array', [0.0, 0.0, 0.0], 'mixed',
              "'model' mode: cap on the slope at zero of v_L (N m s/rad), v_eta_i (1/s), v_pi_i "
              "(N m s/rad): v = y rho^2 / (rho ||y|| + eps + rho^2 / cap); 0: no cap, the "
              "paper's (3.17).", minimum=0.0, length=3),
    ParamSpec('rho_derivative_error', 'bool', False, '-',
              "'model' mode: include in rho_eta_i, rho_pi_i the bound of the derivative error "
              "dU/d(dq) (ddq - ddq_hat) (rigorous for the analysis; over the +/-50 % box it "
              "makes rho_pi ~ 1e7 and no sampled robust term can realise it, docs/design.md).",
              ),
    ParamSpec('k_I_L', 'double', 0.0, '1/s',
              "'model'/'corrected' mode: link-level integral action u_L += k_I_L int e_L dt, "
              "integrated from the end of the start-up (startup_s); 0: none.", minimum=0.0),
    ParamSpec('rate_hz', 'double', 1000.0, 'Hz',
              'Rate the controller is sampled at (one command per state).',
              minimum=0.0, min_exclusive=True),
    ParamSpec('alpha_per_s', 'double', 5.0, '1/s', 'alpha of the filtered error r_L (3.2).',
              minimum=0.0, min_exclusive=True),
    ParamSpec('k_L', 'double', 110.0, '-', 'Gain k_L of u_L (3.15).',
              minimum=0.0, min_exclusive=True),
    ParamSpec('k_eta', 'double_array', [5.0, 5.0], '-', 'Gains k_eta_i of u_eta_i (3.15).',
              minimum=0.0, min_exclusive=True, length='actuators'),
    ParamSpec('k_pi', 'double_array', [5.0, 5.0], '-', 'Gains k_pi_i of u_mi (3.15).',
              minimum=0.0, min_exclusive=True, length='actuators'),
    ParamSpec('eps_L', 'double', 0.01, '-', 'epsilon_L of v_L (3.17).',
              minimum=0.0, min_exclusive=True),
    ParamSpec('eps_eta', 'double_array', [0.1, 0.1], '-', 'epsilon_eta_i of v_eta_i (3.17).',
              minimum=0.0, min_exclusive=True, length='actuators'),
    ParamSpec('eps_pi', 'double_array', [0.1, 0.1], '-', 'epsilon_pi_i of v_pi_i (3.17).',
              minimum=0.0, min_exclusive=True, length='actuators'),
    ParamSpec('smooth_norms', 'bool', False, '-',
              'Use the smooth norms (3.44)-(3.45) in v_L, v_eta_i, v_pi_i (Remark 3.5).'),
    ParamSpec('sigma', 'double', 1e-6, 'norm^2', 'sigma of the smooth norms (3.45).',
              minimum=0.0, min_exclusive=True),
    ParamSpec('regressor_sigma', 'double', 0.0, '(rad/s^2)^2',
              "sigma_Y of the smooth |Y| entry by entry in rho_L's link residual (Section III-D, "
              "bounds.link_residual): sqrt(Y^2 + sigma_Y) >= |Y|, larger by at most "
              "sqrt(sigma_Y) delta_k; its curvature 1/sqrt(sigma_Y) where an entry (a = ddq_d + "
              "alpha de_L) crosses 0 is differentiated twice into u_m (3.14) "
              "(derivative_mode 'model'/'corrected'). 0: sigma.",
              minimum=0.0),
    ParamSpec('uncertainty', 'double', 0.5, '-',
              'Relative bound u on every parameter of uncertain_parameters: the true value lies '
              'in nominal * [1 - u, 1 + u] (Section V: 0.5).',
              minimum=0.0, maximum=0.95),
    ParamSpec('model_mass_position', 'double', 0.0, 'box half-widths',
              "Where in the box the law's model of the link mass lies: link_mass_kg * (1 + "
              'model_mass_position * u), u the bound on the mass (uncertainty, 0 if the mass '
              'is not in uncertain_parameters). The box, and every bound built on it, stays '
              'link_mass_kg * [1 - u, 1 + u]: -1 the lightest link of the box, 0 its centre '
              '(the paper), +1 the heaviest, beyond +1 heavier than every link of the box.',
              minimum=-1.0, maximum=MASS_POSITION_MAX),
    ParamSpec('uncertain_parameters', 'string_array', list(UNCERTAIN), '-',
              'The model parameters the controller does not know exactly (each within '
              '+/- uncertainty); the others, and always the gear ratios and gravity, are taken '
              'as exact. The paper does not say which: default all eight.',
              choices=UNCERTAIN),
    ParamSpec('T_L_bound_Nm', 'double', 0.1, 'N m', 'Bound on |T_L| per joint, used in rho_L.',
              minimum=0.0),
    ParamSpec('T_m_bound_Nm', 'double', 0.1, 'N m', 'Bound on |T_mi| per joint, used in rho_pi_i.',
              minimum=0.0),
    ParamSpec('qd_amplitude_rad', 'double_array', [1.0], 'rad',
              'Desired trajectory q_d = a sin(w t) + c (5.2): amplitude a.', length='joints'),
    ParamSpec('qd_frequency_rad_s', 'double_array', [1.0], 'rad/s',
              'Desired trajectory (5.2): frequency w.', minimum=0.0, length='joints'),
    ParamSpec('qd_offset_rad', 'double_array', [PI_2], 'rad',
              'Desired trajectory (5.2): offset c.', length='joints'),
    ParamSpec('watchdog_s', 'double', 0.1, 's',
              'Without a valid state sample for this long (wall clock), publish one zero-torque '
              'command (stamped with the last answered sample) and report it in the log and on '
              '/diagnostics; control resumes with the next valid sample. After a trip any stamp '
              'starts a new time base (a restarted plant or driver).',
              minimum=0.0, min_exclusive=True),
)

# --- Fault injector node (rlfj_control.nodes.fault_injector). ---
FAULT_INJECTOR_PARAMS: tuple[ParamSpec, ...] = (
    MODEL_PARAMS[0],     # joints
    ParamSpec('schedule', 'string', '', '-',
              "Faults to request at start-up, separated by ';', each 'fail JOINT ACTUATOR AT_S' "
              "or 'restore JOINT ACTUATOR AT_S' (simulated time in s), e.g. "
              "'fail joint1 2 3.0'; '' for none."),
)

# --- Recorder node (rlfj_control.nodes.recorder). ---
RECORDER_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('bag_path', 'string', '', 'path',
              "Bag folder to create (must not exist); '' makes bags/rlfj_<UTC time>."),
    ParamSpec('topics', 'string_array',
              ['/joint_states', '/motor_states', '/motor_commands', '/controller_state',
               '/fault_requests', '/fault_events', '/clock', '/diagnostics'], '-',
              'Topics to record; each must be of a type the recorder knows.'),
)

NODE_PARAMS: dict[str, tuple[ParamSpec, ...]] = {
    'plant': PLANT_PARAMS,
    'controller': CONTROLLER_PARAMS,
    'fault_injector': FAULT_INJECTOR_PARAMS,
    'recorder': RECORDER_PARAMS,
}


def markdown_table(specs: Sequence[ParamSpec]) -> str:
    """The parameters as a Markdown table (the README's tables are made by this)."""
    def fmt(v: Any) -> str:
        if isinstance(v, float):
            return f'{v:.6g}'
        if isinstance(v, list):
            return '[' + ', '.join(fmt(x) for x in v) + ']'
        if isinstance(v, str):
            return repr(v)
        return str(v).lower() if isinstance(v, bool) else str(v)

    def cell(text: str) -> str:          # a '|' of the text (|T_L|) would end the cell
        return text.replace('|', '\\|')

    rows = ['| name | type | unit | default | rule | description |',
            '|---|---|---|---|---|---|']
    for s in specs:
        rows.append(f'| `{s.name}` | {s.kind} | {cell(s.unit)} | `{fmt(s.default)}` '
                    f'| {cell(s.rule())} | {cell(s.description)} |')
    return '\n'.join(rows)


def main() -> None:
    """Print every node's parameter table (for README)."""
    for node, specs in NODE_PARAMS.items():
        print(f'#### {node}\n')
        print(markdown_table(specs))
        print()


if __name__ == '__main__':
    main()
