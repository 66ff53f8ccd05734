"""package.xml parses with catkin_pkg (colcon silently ignores it otherwise) and its
dependencies match what the code imports."""

import ast
import re
import sys
from pathlib import Path

import pytest

catkin_pkg = pytest.importorskip('catkin_pkg.package')

REPO = Path(__file__).resolve().parents[2]

# Import name -> rosdep key in package.xml and the pip requirement name.
PYTHON_DEPS = {
    'numpy': ('python3-numpy', 'numpy'),
    'scipy': ('python3-scipy', 'scipy'),
    'torch': ('python3-torch', 'torch'),
    'open3d': ('python3-open3d-pip', 'open3d'),
    # no rosdep key exists (ros/rosdistro rosdep/python.yaml): pip only, requirements.txt
    'spconv': (None, 'spconv'),
    'skfmm': (None, 'scikit-fmm'),
    'rerun': (None, 'rerun-sdk'),
    'rosbags': ('python3-rosbags-pip', 'rosbags'),
    'yaml': ('python3-yaml', 'pyyaml'),
    'tqdm': ('python3-tqdm', 'tqdm'),
    'matplotlib': ('python3-matplotlib', 'matplotlib'),
    'PIL': ('python3-pil', 'pillow'),
    'h5py': ('python3-h5py', 'h5py'),
    'jsonschema': ('python3-jsonschema', 'jsonschema'),
    # its rosdep key was not checked (no access to rosdistro here): pip, requirements.txt
    'threadpoolctl': (None, 'threadpoolctl'),
}
OWN = {'goal_core', 'goal_ros'}
ROS_RUNTIME = {'rclpy', 'rosgraph_msgs', 'rcl_interfaces', 'builtin_interfaces'}
# Provided by rclpy itself or by the test machinery, never listed separately.
ROS_IMPLIED = {'rpyutils', 'domain_coordinator', 'ament_index_python', 'lifecycle_msgs'}


def _top_imports(root: Path):
    names = set()
    for path in root.rglob('*.py'):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names.update(a.name.split('.')[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names.add(node.module.split('.')[0])
    return names


@pytest.fixture(scope='module')
def package():
    return catkin_pkg.parse_package(str(REPO / 'package.xml'))


def test_package_xml_is_format_3_ament_python(package):
    assert package.name == 'goal_ros'
    assert package.package_format == 3
    assert package.get_build_type() == 'ament_python'
    assert package.licenses and package.maintainers


def test_version_matches_setup_py(package):
    setup_src = (REPO / 'setup.py').read_text()
    assert f"version='{package.version}'" in setup_src
    import goal_core
    assert goal_core.__version__ == package.version


def test_ros_depends_match_goal_ros_imports(package):
    exec_deps = {d.name for d in package.exec_depends}
    used = {n for n in _top_imports(REPO / 'goal_ros')
            if n.endswith('_msgs') or n.endswith('_srvs') or n in ROS_RUNTIME}
    ros_listed = {d for d in exec_deps if not d.startswith('python3-')}
    assert used - ros_listed == set(), f'imported but not in package.xml: {used - ros_listed}'
    assert 'rclpy' in ros_listed


def test_python_depends_cover_third_party_imports(package):
    exec_deps = {d.name for d in package.exec_depends}
    requirements = {re.split(r'[<>=\[ ]', line.strip())[0].lower()
                    for f in ('requirements.txt',)
                    for line in (REPO / f).read_text().splitlines()
                    if line.strip() and not line.startswith('#')}
    used = (_top_imports(REPO / 'goal_core') | _top_imports(REPO / 'goal_ros')) - OWN
    third_party = {n for n in used if n not in sys.stdlib_module_names
                   and not (n.endswith('_msgs') or n.endswith('_srvs') or n in ROS_RUNTIME)
                   and n not in ROS_IMPLIED}
    unknown = third_party - set(PYTHON_DEPS)
    assert not unknown, f'add these imports to PYTHON_DEPS, package.xml and requirements: {unknown}'
    for name in third_party:
        rosdep_key, pip_name = PYTHON_DEPS[name]
        assert rosdep_key is None or rosdep_key in exec_deps, \
            f'{name} is imported; package.xml lacks {rosdep_key}'
        assert pip_name in requirements, f'{name} is imported; requirements.txt lacks {pip_name}'


# Keys that ros/rosdistro's rosdep/*.yaml do not define: rosdep install would fail on them.
NOT_ROSDEP_KEYS = {'python3-spconv-pip', 'python3-scikit-fmm-pip', 'python3-rerun-sdk-pip',
                   'python3-pytorch-pip'}


def test_no_rosdep_key_that_does_not_exist(package):
    deps = {d.name for d in package.exec_depends + package.test_depends}
    assert not deps & NOT_ROSDEP_KEYS, deps & NOT_ROSDEP_KEYS


def test_every_node_entry_point_has_a_main():
    setup_src = (REPO / 'setup.py').read_text()
    nodes = re.search(r'NODES = \(([^)]*)\)', setup_src).group(1)
    for name in re.findall(r"'(\w+)'", nodes):
        mod = REPO / 'goal_ros' / 'nodes' / f'{name}.py'
        tree = ast.parse(mod.read_text())
        assert any(isinstance(n, ast.FunctionDef) and n.name == 'main' for n in tree.body), name
