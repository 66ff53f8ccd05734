"""The layering rule: goal_core is pure Python; ROS types stop at goal_ros.

Parses every module with ``ast`` (no import side effects) and fails with the file, line
and offending import.
"""

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
CORE = REPO / 'goal_core'

FORBIDDEN_PREFIXES = ('rclpy', 'rosidl', 'rosgraph', 'rcl_interfaces', 'builtin_interfaces',
                      'tf2', 'launch', 'ament_index_python', 'goal_ros', 'rosbags')


def _imports(path: Path):
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.lineno, node.module
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
              and node.func.attr == 'import_module' and node.args
              and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)):
            yield node.lineno, node.args[0].value


def _is_forbidden(module: str) -> bool:
    top = module.split('.')[0]
    return top.endswith('_msgs') or top.endswith('_srvs') or any(
        top == p or top.startswith(p + '_') or top.startswith(p) and p == 'rosidl'
        for p in FORBIDDEN_PREFIXES)


def core_files():
    return sorted(CORE.rglob('*.py'))


def test_core_has_modules():
    assert len(core_files()) > 10


@pytest.mark.parametrize('path', core_files(), ids=lambda p: str(p.relative_to(REPO)))
def test_goal_core_never_imports_ros(path):
    bad = [(line, mod) for line, mod in _imports(path) if _is_forbidden(mod)]
    assert not bad, f'{path.relative_to(REPO)} imports ROS-side modules: {bad}'


@pytest.mark.parametrize('path', [p for p in core_files() if 'cli' not in p.parts],
                         ids=lambda p: str(p.relative_to(REPO)))
def test_goal_core_library_never_prints(path):
    """Libraries log; only the CLI layer (goal_core/cli) may print."""
    tree = ast.parse(path.read_text())
    calls = [n.lineno for n in ast.walk(tree)
             if isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id == 'print']
    basic = [n.lineno for n in ast.walk(tree)
             if isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute)
             and n.func.attr == 'basicConfig']
    assert not calls, f'{path.relative_to(REPO)} calls print() at lines {calls}; use logging'
    assert not basic, f'{path.relative_to(REPO)} configures logging at lines {basic}'


def test_detector_catches_a_violation(tmp_path):
    """The check itself must be able to fail."""
    f = tmp_path / 'bad.py'
    f.write_text('import rclpy\nfrom sensor_msgs.msg import Image\nfrom goal_ros import convert\n'
                 'import importlib\nimportlib.import_module("nav_msgs.msg")\nimport numpy\n')
    found = [m for _, m in _imports(f) if _is_forbidden(m)]
    assert found == ['rclpy', 'sensor_msgs.msg', 'goal_ros', 'nav_msgs.msg']


# Import cycles inside goal_core that are known and owned elsewhere (remove once untied);
# none since dit <-> conditional was untied (models.py builds either).
KNOWN_CYCLES = set()


def _module_name(path: Path, root: Path) -> str:
    parts = path.relative_to(root).with_suffix('').parts
    return '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)


def _import_cycles(files, root: Path = REPO):
    """Strongly connected groups (size > 1) of the goal_core import graph, lazy imports included."""
    mods = {_module_name(p, root): p for p in files}
    graph = {m: set() for m in mods}
    for m, p in mods.items():
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                graph[m] |= {t for t in [node.module] + [f'{node.module}.{a.name}' for a in node.names]
                             if t in mods}
            elif isinstance(node, ast.Import):
                graph[m] |= {a.name for a in node.names if a.name in mods}
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = set()
            while True:
                w = stack.pop()
                on.discard(w)
                group.add(w)
                if w == v:
                    break
            if len(group) > 1:
                out.append(frozenset(group))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_goal_core_has_no_import_cycles():
    cycles = [c for c in _import_cycles(core_files()) if c not in KNOWN_CYCLES]
    assert not cycles, f'import cycles in goal_core: {[sorted(c) for c in cycles]}'


def test_cycle_detector_catches_a_cycle(tmp_path):
    pkg = tmp_path / 'goal_core'
    pkg.mkdir()
    (pkg / 'a.py').write_text('from goal_core.b import x\n')
    (pkg / 'b.py').write_text('def f():\n    from goal_core import a\n')
    (pkg / 'c.py').write_text('import goal_core.a\n')
    found = _import_cycles(sorted(pkg.glob('*.py')), root=tmp_path)
    assert found == [frozenset({'goal_core.a', 'goal_core.b'})]
