"""Style of every Python file of the repository: flake8 (pycodestyle and pyflakes), as ROS 2
packages check theirs with ament_flake8, with the settings of setup.cfg's [flake8] section
(lines up to 100 columns). pyflakes' part is the one that finds defects: unused imports and
variables are dead code, undefined names are bugs."""
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_flake8_finds_nothing():
    done = subprocess.run([sys.executable, '-m', 'flake8', '--config', str(ROOT / 'setup.cfg'),
                           str(ROOT)], capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0 and not done.stdout, (
        f'flake8 found {len(done.stdout.splitlines())} problem(s):\n{done.stdout}{done.stderr}')
