"""
No import circles in parabot_model: every import, module-level or inside a function.

Each module's source is parsed with ``ast`` (nothing is imported, so a late import that
dodges a circle at run time is still an edge), the package-internal imports form a directed
graph, and any cycle fails the test, named module by module.
"""

import ast
from pathlib import Path

import pytest

PACKAGE_DIR = Path(__file__).resolve().parents[1] / 'parabot_model'


def module_files(package_dir: Path):
    """{dotted module name: path} of every .py file of the package rooted at package_dir."""
    root = package_dir.parent
    out = {}
    for path in sorted(package_dir.rglob('*.py')):
        parts = list(path.relative_to(root).with_suffix('').parts)
        if parts[-1] == '__init__':
            parts.pop()
        out['.'.join(parts)] = path
    return out


def _resolve(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    """Return the absolute name of the module a ``from ... import`` reads from."""
    if not node.level:
        return node.module or ''
    base = module.split('.') if is_package else module.split('.')[:-1]
    base = base[:len(base) - (node.level - 1)]
    return '.'.join(base + ([node.module] if node.module else []))


def import_graph(package_dir: Path):
    """Return {module: {imported module of the same package}} from every import statement."""
    files = module_files(package_dir)
    graph = {}
    for name, path in files.items():
        is_package = path.name == '__init__.py'
        deps = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                source = _resolve(name, is_package, node)
                # `from pkg import mod` reads the submodule pkg.mod, `from pkg import name`
                # the module pkg (a parent package is initialised before its modules anyway)
                targets = [f'{source}.{alias.name}' if f'{source}.{alias.name}' in files
                           else source for alias in node.names]
            else:
                continue
            deps.update(t for t in targets if t in files and t != name)
        graph[name] = deps
    return graph


def find_cycles(graph):
    """
    Every elementary cycle found by a depth-first search, each as [a, b, ..., a].

    One cycle per back edge (enough to name each circle; a circle through several back edges
    is reported once per edge).
    """
    cycles, state, stack = [], {}, []

    def visit(node):
        state[node] = 'open'
        stack.append(node)
        for dep in sorted(graph.get(node, ())):
            if state.get(dep) == 'open':
                cycles.append(stack[stack.index(dep):] + [dep])
            elif dep not in state:
                visit(dep)
        stack.pop()
        state[node] = 'done'

    for node in sorted(graph):
        if node not in state:
            visit(node)
    return cycles


def test_parabot_model_has_no_import_cycle():
    graph = import_graph(PACKAGE_DIR)
    assert len(graph) >= 25 and 'parabot_model.limits' in graph   # the walk found the package
    cycles = find_cycles(graph)
    assert not cycles, 'import cycles: ' + '; '.join(' -> '.join(c) for c in cycles)


def test_the_graph_sees_late_relative_and_submodule_imports():
    graph = import_graph(PACKAGE_DIR)
    # module level, relative one and two levels up, and `from . import module`
    assert 'parabot_model.description' in graph['parabot_model.geometry']
    assert 'parabot_model.robot' in graph['parabot_model.sizing.optimise']
    assert 'parabot_model.limits' in graph['parabot_model.robot']
    # inside a function (dynamics loads the generated module on first use)
    assert 'parabot_model._dynamics_generated' in graph['parabot_model.dynamics']


def _write_package(tmp_path, files):
    pkg = tmp_path / 'pkg'
    pkg.mkdir()
    (pkg / '__init__.py').write_text('')
    for name, text in files.items():
        (pkg / name).write_text(text)
    return pkg


@pytest.mark.parametrize('files, expected', [
    # a late import inside a function still closes the circle
    ({'a.py': 'from .b import f\n', 'b.py': 'def f():\n    from .a import g\n'},
     ['pkg.a', 'pkg.b', 'pkg.a']),
    # three modules, absolute and `from . import` forms
    ({'a.py': 'import pkg.b\n', 'b.py': 'from . import c\n', 'c.py': 'from pkg.a import x\n'},
     ['pkg.a', 'pkg.b', 'pkg.c', 'pkg.a']),
])
def test_a_cycle_is_found_and_named(tmp_path, files, expected):
    cycles = find_cycles(import_graph(_write_package(tmp_path, files)))
    assert cycles == [expected]


def test_no_cycle_in_a_chain(tmp_path):
    pkg = _write_package(tmp_path, {'a.py': 'from .b import f\n', 'b.py': 'import math\n'})
    assert find_cycles(import_graph(pkg)) == []
