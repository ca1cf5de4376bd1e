"""Read a ROS 2 parameters YAML file (the ``--params-file`` format) without ROS.

The offline simulator, the bringup and the tests read the same files the nodes get, through
the same specs: a ``/**`` section applies to every node (each takes the names it declares, as
rcl does), a section named after the node must hold only that node's parameters.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from .params import NODE_PARAMS, ParameterError, validate


def read_params_file(path: str | Path) -> dict[str, Any]:
    """Parse the YAML file; raise ParameterError naming the file on any malformation."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise ParameterError(f'cannot read parameters file {path}: {exc.strerror}') from None
    except yaml.YAMLError as exc:
        raise ParameterError(f'parameters file {path} is not valid YAML: {exc}') from None
    if not isinstance(data, dict):
        raise ParameterError(f'parameters file {path}: expected a mapping of node names')
    for key, section in data.items():
        if not isinstance(section, dict) or not isinstance(section.get('ros__parameters'), dict):
            raise ParameterError(
                f"parameters file {path}: section '{key}' needs a 'ros__parameters' mapping")
    return data


def node_params(path: str | Path, node: str) -> dict[str, Any]:
    """Validated parameters of ``node`` ('plant', 'controller', ...) from a params file."""
    specs = NODE_PARAMS[node]
    known = {s.name for s in specs}
    data = read_params_file(path)
    values: dict[str, Any] = {}
    for key in ('/**', node, '/' + node):
        section = data.get(key, {}).get('ros__parameters', {})
        if key == '/**':
            section = {k: v for k, v in section.items() if k in known}
        values.update(section)
    return validate(specs, values, section=f"{path} section '{node}'")
