"""A real ``colcon build`` gives the layout ``ros2 run goal_ros <node>`` relies on.

ros2cli is not available as a wheel, so the test does what ``ros2 run`` does: find the
package prefix through the ament index (``AMENT_PREFIX_PATH``) and look for an executable
named like the node in ``<prefix>/lib/goal_ros/``.
"""

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
COLCON = Path(sys.executable).parent / 'colcon'

pytestmark = pytest.mark.skipif(not COLCON.exists(), reason='colcon-core not installed')


def _entry_points():
    src = (REPO / 'setup.py').read_text()
    nodes = re.findall(r"'(\w+)'", re.search(r'NODES = \(([^)]*)\)', src).group(1))
    return nodes + ['bringup', 'goal']


@pytest.fixture(scope='module')
def install(tmp_path_factory):
    ws = tmp_path_factory.mktemp('ws')
    src = ws / 'src' / 'goal_ros'
    files = subprocess.run(['git', 'ls-files', '-co', '--exclude-standard'], cwd=REPO,
                           capture_output=True, text=True, check=True).stdout.split()
    for rel in files:
        if not (REPO / rel).is_file():
            continue
        (src / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(REPO / rel, src / rel)
    env = dict(os.environ, COLCON_HOME=str(ws / '.colcon'))
    proc = subprocess.run([str(COLCON), 'build', '--base-paths', 'src'], cwd=ws, env=env,
                          capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return ws / 'install'


def test_every_node_executable_is_where_ros2_run_looks(install):
    from ament_index_python.packages import get_package_prefix
    os.environ['AMENT_PREFIX_PATH'] = str(install / 'goal_ros')
    prefix = Path(get_package_prefix('goal_ros'))
    assert prefix == install / 'goal_ros'
    for exe in _entry_points():
        path = prefix / 'lib' / 'goal_ros' / exe
        assert path.is_file() and os.access(path, os.X_OK), f'missing executable {path}'


def test_ament_marker_package_xml_config_and_launch_installed(install):
    share = install / 'goal_ros' / 'share'
    assert (share / 'ament_index' / 'resource_index' / 'packages' / 'goal_ros').is_file()
    assert (share / 'goal_ros' / 'package.xml').is_file()
    assert (share / 'goal_ros' / 'config').is_dir()
    assert (share / 'goal_ros' / 'launch').is_dir()
    for rel in ('config', 'launch'):
        shipped = {p.name for p in (REPO / rel).glob('*') if p.is_file()
                   and (p.suffix == '.yaml' or p.name.endswith('.launch.py'))}
        installed = {p.name for p in (share / 'goal_ros' / rel).glob('*')}
        assert shipped <= installed, f'{rel}: not installed: {shipped - installed}'
    # The ament_python build type was used (not colcon's silent fallback to plain python).
    assert (share / 'goal_ros' / 'hook' / 'ament_prefix_path.dsv').is_file()


def test_installed_goal_script_runs(install):
    site = next((install / 'goal_ros' / 'lib').glob('python3*/site-packages'))
    env = dict(os.environ, PYTHONPATH=str(site))
    out = subprocess.run([sys.executable, str(install / 'goal_ros' / 'lib' / 'goal_ros' / 'goal'),
                          '--help'], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert 'world' in out.stdout and 'demo' in out.stdout
