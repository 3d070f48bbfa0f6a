"""The import graph of the package, read with ``ast`` (docs/architecture.md, "Layers").

Every import of every module counts, also the lazy ones inside functions. The rules:

1. Subpackages form layers and every arrow points down (LAYERS, lowest first); in
   particular there is no cycle between subpackages. The top-level modules ``errors`` and
   ``timebase`` (and the package's ``__init__``, the version) are the foundation every layer
   may use; ``cli`` sits on top.
2. The ROS-free layers (model, patient, analysis) import no ROS package, not even lazily.
3. recording/ imports ROS only lazily (inside a function) and only what writing a bag needs:
   ``rclpy.serialization`` (bag.py) and ``ament_index_python`` (schema.py finds the .msg
   files); reading a bag (reader.py) needs no ROS at all.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE_DIR = Path(__file__).resolve().parent.parent / 'af_hemo_ros'
PACKAGE = 'af_hemo_ros'
FOUNDATION = ('', 'errors', 'timebase')            # '' = af_hemo_ros/__init__.py
LAYERS = ('model', 'patient', 'recording', 'analysis', 'ros', 'controllers', 'tools', 'cli')
ROS_FREE = ('model', 'patient', 'analysis')
ROS_PACKAGES = frozenset({
    'rclpy', 'rcl_interfaces', 'rcl', 'rmw', 'af_hemo_msgs', 'std_msgs', 'std_srvs',
    'builtin_interfaces', 'rosgraph_msgs', 'geometry_msgs', 'sensor_msgs', 'diagnostic_msgs',
    'ament_index_python', 'launch', 'launch_ros', 'rosbag2_py', 'rosidl_runtime_py',
    'rosidl_parser', 'rpyutils', 'unique_identifier_msgs', 'type_description_interfaces'})
RECORDING_LAZY_ROS = {'rclpy.serialization': {'bag'}, 'ament_index_python.packages': {'schema'}}


class Import:
    def __init__(self, module: str, target: str, lazy: bool, line: int):
        self.module = module        # importing module, dotted, relative to the package
        self.target = target        # imported module, absolute dotted name
        self.lazy = lazy            # inside a function body
        self.line = line

    def __repr__(self):
        return f'{self.module}:{self.line} imports {self.target}{" (lazy)" if self.lazy else ""}'


def _module_name(path: Path, package_dir: Path = PACKAGE_DIR) -> str:
    rel = path.relative_to(package_dir).with_suffix('')
    parts = [p for p in rel.parts if p != '__init__']
    return '.'.join(parts)


def _imports_of(path: Path, package_dir: Path = PACKAGE_DIR) -> list[Import]:
    module = _module_name(path, package_dir)
    is_package = path.name == '__init__.py'
    package_parts = [PACKAGE] + (module.split('.') if module else [])
    if not is_package:
        package_parts = package_parts[:-1]
    out: list[Import] = []

    def visit(node, lazy: bool):
        for child in ast.iter_child_nodes(node):
            inner = lazy or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
            if isinstance(child, ast.Import):
                out.extend(Import(module, a.name, lazy, child.lineno) for a in child.names)
            elif isinstance(child, ast.ImportFrom):
                if child.level:
                    base = package_parts[:len(package_parts) - child.level + 1]
                    target = '.'.join(base + ([child.module] if child.module else []))
                else:
                    target = child.module
                names = [f'{target}.{a.name}' for a in child.names]
                # `from af_hemo_ros import x` may import a submodule x: count it as one
                out.append(Import(module, target, lazy, child.lineno))
                out.extend(Import(module, n, lazy, child.lineno) for n in names
                           if n.startswith(PACKAGE + '.') and _is_module(n, package_dir))
            visit(child, inner)

    visit(ast.parse(path.read_text(), filename=str(path)), False)
    return out


def _is_module(dotted: str, package_dir: Path) -> bool:
    rel = Path(*dotted.split('.')[1:])
    return (package_dir / rel).with_suffix('.py').is_file() or (package_dir / rel / '__init__.py').is_file()


def _layer(dotted_in_package: str) -> str:
    return dotted_in_package.split('.')[0] if dotted_in_package else ''


ALL_IMPORTS = [imp for path in sorted(PACKAGE_DIR.rglob('*.py')) for imp in _imports_of(path)]


def _internal_edges():
    """(from layer, to layer, Import) for every import between different layers."""
    for imp in ALL_IMPORTS:
        if imp.target != PACKAGE and not imp.target.startswith(PACKAGE + '.'):
            continue
        src = _layer(imp.module)
        dst = _layer(imp.target[len(PACKAGE) + 1:])
        if src != dst:
            yield src, dst, imp


def test_the_walk_sees_every_module_and_the_known_arrows():
    modules = {_module_name(p) for p in PACKAGE_DIR.rglob('*.py')}
    assert {'model.integrator', 'ros.node', 'analysis.analyze', 'recording.bag', 'cli'} <= modules
    layers_seen = {_layer(m) for m in modules}
    assert layers_seen <= set(LAYERS) | set(FOUNDATION), f'a module outside every layer: {layers_seen}'
    edges = {(s, d) for s, d, _ in _internal_edges()}
    assert ('ros', 'model') in edges and ('analysis', 'recording') in edges


def test_every_arrow_between_subpackages_points_down():
    rank = {name: i for i, name in enumerate(LAYERS)}
    upward = [imp for src, dst, imp in _internal_edges()
              if dst not in FOUNDATION and (src in FOUNDATION or rank[dst] > rank[src])]
    assert not upward, 'imports against the layer order ' + ' < '.join(LAYERS) + ':\n' + \
        '\n'.join(map(repr, upward))


def test_no_cycle_between_subpackages():
    graph: dict[str, set[str]] = {}
    for src, dst, _ in _internal_edges():
        graph.setdefault(src, set()).add(dst)
    state: dict[str, int] = {}
    path: list[str] = []

    def dfs(node):
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                pytest.fail('import cycle between subpackages: ' + ' -> '.join(path[path.index(nxt):] + [nxt]))
            if nxt not in state:
                dfs(nxt)
        path.pop()
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            dfs(node)


@pytest.mark.parametrize('layer', ROS_FREE)
def test_ros_free_layers_import_no_ros(layer):
    bad = [imp for imp in ALL_IMPORTS if _layer(imp.module) == layer
           and imp.target.split('.')[0] in ROS_PACKAGES]
    assert not bad, f'{layer}/ must stay ROS-free:\n' + '\n'.join(map(repr, bad))


def test_recording_imports_ros_only_lazily_and_only_to_write():
    ros = [imp for imp in ALL_IMPORTS if _layer(imp.module) == 'recording'
           and imp.target.split('.')[0] in ROS_PACKAGES]
    bad = [imp for imp in ros if not imp.lazy
           or imp.module.split('.')[-1] not in RECORDING_LAZY_ROS.get(imp.target, set())]
    assert not bad, 'recording/ may import only ' + repr(RECORDING_LAZY_ROS) + ', lazily:\n' + \
        '\n'.join(map(repr, bad))


def test_the_rules_catch_a_violation(tmp_path):
    """The walker itself: a lazy ROS import and an upward relative import are both seen."""
    fake = tmp_path / 'af_hemo_ros'
    (fake / 'model').mkdir(parents=True)
    (fake / 'ros').mkdir()
    for init in ('__init__.py', 'model/__init__.py', 'ros/__init__.py', 'ros/node.py'):
        (fake / init).write_text('')
    (fake / 'model' / 'bad.py').write_text('def f():\n    import rclpy\n    from ..ros import node\n')
    found = _imports_of(fake / 'model' / 'bad.py', fake)
    assert [(i.target, i.lazy) for i in found] == [('rclpy', True), ('af_hemo_ros.ros', True),
                                                   ('af_hemo_ros.ros.node', True)]
