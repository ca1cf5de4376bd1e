"""Parameter specs, validation and the params files (no ROS)."""
from pathlib import Path

import pytest

from rlfj_control.core.config import node_params, read_params_file
from rlfj_control.core.params import (CONTROLLER_PARAMS, NODE_PARAMS, PLANT_PARAMS,
                                      ParameterError, markdown_table, validate)

CONFIG = Path(__file__).resolve().parents[1] / 'config'


@pytest.mark.parametrize('node', sorted(NODE_PARAMS))
def test_paper_yaml_is_valid_for_every_node(node):
    params = node_params(CONFIG / 'paper.yaml', node)
    assert set(params) == {s.name for s in NODE_PARAMS[node]}


def test_paper_yaml_holds_the_papers_numbers():
    c = node_params(CONFIG / 'paper.yaml', 'controller')
    p = node_params(CONFIG / 'paper.yaml', 'plant')
    assert (c['k_L'], c['k_eta'], c['k_pi']) == (110.0, [5.0, 5.0], [5.0, 5.0])
    assert (c['eps_L'], c['eps_eta'], c['eps_pi']) == (0.01, [0.1, 0.1], [0.1, 0.1])
    assert c['uncertainty'] == 0.5
    assert p['K1_Nm_per_rad'] == p['K2_Nm_per_rad'] == [10.0]
    assert p['J1_kgm2'] == p['B2_Nms_per_rad'] == [1.0]
    assert p['T_L_amplitude_Nm'] == p['T_m_amplitude_Nm'] == 0.1
    assert p['torque_limit_Nm'] == [50.0, 50.0]


@pytest.mark.parametrize('name, value, words', [
    ('k_L', -1.0, ["'k_L'", '> 0']),
    ('eps_eta', [0.1, 0.0], ["'eps_eta'[1]", '> 0']),
    ('k_pi', [5.0], ["'k_pi'", 'two entries']),
    ('rate_hz', 0.0, ["'rate_hz'", '> 0']),
    ('law', 'pid', ["'law'", 'one of robust']),
    ('derivative_mode', 'exact', ["'derivative_mode'", 'one of']),
    ('alpha_per_s', float('nan'), ["'alpha_per_s'", 'finite']),
    ('link_mass_kg', [1.0, 2.0], ["'link_mass_kg'", 'one entry per joint']),
    ('uncertainty', 1.5, ["'uncertainty'", '<= 0.95']),
    ('uncertain_parameters', ['link_mass_kg', 'link_mass'],
     ["'uncertain_parameters'[1] = 'link_mass'", 'each one of link_mass_kg, link_length_m']),
    ('uncertain_parameters', ['K1_Nm_per_rad', 'K1_Nm_per_rad'],
     ["'uncertain_parameters'", 'unique']),
])
def test_bad_controller_value_is_refused_naming_parameter_and_rule(name, value, words):
    with pytest.raises(ParameterError) as err:
        validate(CONTROLLER_PARAMS, {name: value})
    for w in words:
        assert w in str(err.value)


def test_unknown_parameter_is_refused():
    with pytest.raises(ParameterError, match='unknown parameter.*k_LL'):
        validate(CONTROLLER_PARAMS, {'k_LL': 1.0})


def test_node_section_typo_in_file_is_refused(tmp_path):
    f = tmp_path / 'p.yaml'
    f.write_text('plant:\n  ros__parameters:\n    dt: 0.001\n')
    with pytest.raises(ParameterError, match="unknown parameter.*section 'plant'.*: dt"):
        node_params(f, 'plant')


def test_wildcard_section_gives_each_node_only_its_names(tmp_path):
    f = tmp_path / 'p.yaml'
    f.write_text("/**:\n  ros__parameters:\n    joints: [a]\n    k_L: 3.0\n    dt_s: 0.002\n")
    assert node_params(f, 'plant')['dt_s'] == 0.002
    assert node_params(f, 'controller')['k_L'] == 3.0
    assert node_params(f, 'fault_injector')['joints'] == ['a']


@pytest.mark.parametrize('text, words', [
    ('plant: [1, 2\n', 'not valid YAML'),
    ('- a\n- b\n', 'expected a mapping'),
    ('plant:\n  params: {}\n', "needs a 'ros__parameters'"),
])
def test_malformed_file_gives_clear_error(tmp_path, text, words):
    f = tmp_path / 'bad.yaml'
    f.write_text(text)
    with pytest.raises(ParameterError, match=words):
        read_params_file(f)


def test_missing_file_names_it(tmp_path):
    with pytest.raises(ParameterError, match='cannot read parameters file.*nope.yaml'):
        read_params_file(tmp_path / 'nope.yaml')


def test_readme_tables_are_generated_from_the_specs():
    readme = (CONFIG.parent / 'README.md').read_text()
    for node, specs in NODE_PARAMS.items():
        assert markdown_table(specs) in readme, f'README table of {node} is stale: ' \
            'regenerate with python -m rlfj_control.core.params'


def test_every_plant_spec_has_a_unit_and_description():
    for s in PLANT_PARAMS + CONTROLLER_PARAMS:
        assert s.unit and s.description, s.name
