"""package.xml declares what the installed package imports, so that ``rosdep install`` on a
real Jazzy install (README, "On a ROS 2 Jazzy install") brings it: every module imported
anywhere in rlfj_control and rlfj_sim (module level or inside a function) is the standard
library's, the package's own, or has its rosdep key in package.xml, or is one of the pip-only
libraries of README's install line."""
import ast
import re
import sys
import xml.etree.ElementTree as ET

from conftest import ROOT

OWN = {'rlfj_control', 'rlfj_sim', 'rlfj_msgs'}
#: import name -> rosdep key (ROS packages are their own key)
ROSDEP = {'numpy': 'python3-numpy', 'numba': 'python3-numba', 'yaml': 'python3-yaml',
          'scipy': 'python3-scipy', 'matplotlib': 'python3-matplotlib', 'tqdm': 'python3-tqdm',
          'rclpy': 'rclpy', 'rcl_interfaces': 'rcl_interfaces', 'std_msgs': 'std_msgs',
          'sensor_msgs': 'sensor_msgs', 'rosgraph_msgs': 'rosgraph_msgs',
          'diagnostic_msgs': 'diagnostic_msgs', 'ament_index_python': 'ament_index_python'}
#: import name -> the distribution README's pip line installs (no rosdep key)
PIP = {'rosbags': 'rosbags', 'mcap': 'mcap', 'mcap_ros2': 'mcap-ros2-support'}


def imported_modules() -> dict[str, str]:
    """Top-level module name -> the first file importing it, over the installed packages."""
    found = {}
    for folder in ('rlfj_control', 'rlfj_sim'):
        for path in sorted((ROOT / folder).rglob('*.py')):
            for node in ast.walk(ast.parse(path.read_text(), str(path))):
                if isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level == 0:
                    names = [node.module]
                else:
                    continue
                for name in names:
                    found.setdefault(name.split('.')[0], str(path.relative_to(ROOT)))
    return found


def readme_pip_pins() -> dict[str, str]:
    """distribution -> version of README's install line 'pip install NAME==VERSION ...'."""
    readme = (ROOT / 'README.md').read_text()
    pip_line = next(line for line in readme.splitlines() if line.startswith('pip install '))
    return dict(re.findall(r'([A-Za-z0-9_.-]+)==(\S+)', pip_line))


def test_every_import_is_declared():
    root = ET.parse(ROOT / 'package.xml').getroot()
    declared = {e.text for e in root if e.tag in ('depend', 'exec_depend')}
    pip_pins = readme_pip_pins()
    missing = []
    for name, where in imported_modules().items():
        if name in sys.stdlib_module_names or name in OWN:
            continue
        if name in PIP:
            if PIP[name] not in pip_pins:
                missing.append(f'{name} ({where}): not on README\'s pip line')
        elif ROSDEP.get(name) not in declared:
            missing.append(f'{name} ({where}): no <depend>/<exec_depend> '
                           f'{ROSDEP.get(name, "(add its rosdep key to ROSDEP)")} in package.xml')
    assert not missing, 'imports package.xml does not declare:\n' + '\n'.join(missing)


def test_the_pip_pins_are_the_environment_s():
    """README's pip line pins the versions requirements.txt installs here."""
    pins = dict(re.findall(r'^([A-Za-z0-9_.-]+)==(\S+)$', (ROOT / 'requirements.txt').read_text(),
                           re.M))
    for dist, version in readme_pip_pins().items():
        assert pins.get(dist) == version, (dist, version, pins.get(dist))
