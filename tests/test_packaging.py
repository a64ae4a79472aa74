"""
Packaging: imports declared in package.xml, files from outside installed only with a reason.

Packaging: every import of each package is declared in its package.xml, and a package
installs nothing from outside its own directory without saying why in its setup.py.

Imports are read with ast from every module of the package (test/ apart), including imports
inside functions and optional ones; the standard library, the package itself and relative
imports need no declaration. An import name maps to its rosdep key: a ROS package is its own
key, a Python library has the key of rosdistro's rosdep/python.yaml (PYTHON_KEYS), and a
pip-only library one of ros_ws/rosdep.yaml.
"""

import ast
import os
from pathlib import Path
import re
import runpy
import sys
from unittest import mock
import xml.etree.ElementTree as ET

import pytest
import yaml

REPO = Path(__file__).resolve().parents[1]
SRC = REPO / 'ros_ws' / 'src'
PYTHON_PACKAGES = ['parabot_model', 'parabot_control']
# import name -> rosdep key (rosdistro rosdep/python.yaml; *-pip keys: ros_ws/rosdep.yaml)
PYTHON_KEYS = {
    'numpy': 'python3-numpy',
    'yaml': 'python3-yaml',
    'matplotlib': 'python3-matplotlib',
    'sympy': 'python3-sympy',
    'scipy': 'python3-scipy',
    'cvxpy': 'python3-cvxpy-pip',
    'ruckig': 'python3-ruckig-pip',
    'mcap': 'python3-mcap-pip',
    'PIL': 'python3-pil',
    'foxglove': 'python3-foxglove-sdk-pip',
    'imageio_ffmpeg': 'python3-imageio-ffmpeg-pip',
    'numba': 'python3-numba-pip',
    'ompl': 'python3-ompl-pip',
}
RUN_DEPENDS = ('exec_depend', 'depend', 'build_export_depend')


def package_xml(package):
    root = ET.parse(SRC / package / 'package.xml').getroot()
    assert root.get('format') == '3', f'{package}/package.xml: format {root.get("format")}'
    assert root.findtext('name') == package
    return root


def declared(package, tags=RUN_DEPENDS):
    root = package_xml(package)
    return {e.text.strip() for tag in tags for e in root.findall(tag)}


def imports_of(package, src=SRC):
    """{top-level import name: [module:line, ...]} over the package's modules."""
    found = {}
    for path in sorted((src / package / package).rglob('*.py')):
        tree = ast.parse(path.read_text(), str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.split('.')[0]
                where = f'{path.relative_to(src)}:{node.lineno}'
                found.setdefault(top, []).append(where)
    return {k: v for k, v in found.items()
            if k not in sys.stdlib_module_names and k != package}


def is_ros_package(name) -> bool:
    """
    Return whether `name` is a ROS package (ament index or this workspace).

    A package of the ament index (ROS wheels or a system install) or of this workspace.
    """
    from ament_index_python.packages import get_package_share_directory, \
        PackageNotFoundError
    if (SRC / name / 'package.xml').is_file():
        return True
    try:
        get_package_share_directory(name)
    except PackageNotFoundError:
        return False
    return True


def rosdep_key(name) -> str:
    if name in PYTHON_KEYS:
        return PYTHON_KEYS[name]
    if is_ros_package(name):
        return name
    return ''


def local_rosdep_keys():
    return set(yaml.safe_load((REPO / 'ros_ws' / 'rosdep.yaml').read_text()))


@pytest.mark.parametrize('package', PYTHON_PACKAGES)
def test_every_import_is_declared(package):
    deps = declared(package)
    missing, unknown = [], []
    for name, where in sorted(imports_of(package).items()):
        key = rosdep_key(name)
        if not key:
            unknown.append(f'{name} ({where[0]})')
        elif key not in deps:
            missing.append(f'<exec_depend>{key}</exec_depend> for import {name} ({where[0]})')
    assert not unknown, (f'{package}: imports with no known rosdep key (add one to '
                         f'PYTHON_KEYS, or ros_ws/rosdep.yaml for a pip-only one): {unknown}')
    assert not missing, f'{package}/package.xml lacks:\n' + '\n'.join(missing)


def test_pip_keys_are_defined_locally():
    """A *-pip key is in no rosdistro list: ros_ws/rosdep.yaml must define it for rosdep."""
    local = local_rosdep_keys()
    for package in PYTHON_PACKAGES + ['parabot_interfaces']:
        for key in declared(package, RUN_DEPENDS + ('test_depend', 'build_depend')):
            if key.endswith('-pip'):
                assert key in local, f'{package}: {key} is not defined in ros_ws/rosdep.yaml'


def test_the_import_reader_sees_a_late_import(tmp_path):
    """
    The import reader finds the late imports, inside functions.

    The reader finds imports inside functions (the late ones a grep of the header
    misses): a package with one such import must list it.
    """
    pkg = tmp_path / 'demo_pkg' / 'demo_pkg'
    pkg.mkdir(parents=True)
    (pkg / '__init__.py').write_text('import os\n\n\ndef f():\n    import ruckig\n'
                                     '    from numpy.linalg import norm\n')
    assert set(imports_of('demo_pkg', tmp_path)) == {'ruckig', 'numpy'}


def setup_kwargs(package):
    """Return the keyword arguments setup.py passes to setuptools.setup (run in its directory)."""
    captured = {}
    with mock.patch('setuptools.setup', lambda **kw: captured.update(kw)):
        cwd = Path.cwd()
        try:
            os.chdir(SRC / package)
            runpy.run_path(str(SRC / package / 'setup.py'), run_name='__main__')
        finally:
            os.chdir(cwd)
    return captured


def comments(path):
    return '\n'.join(line.split('#', 1)[1] for line in path.read_text().splitlines()
                     if '#' in line)


@pytest.mark.parametrize('package', PYTHON_PACKAGES)
def test_files_from_outside_the_package_are_explained(package):
    here = (SRC / package).resolve()
    kwargs = setup_kwargs(package)
    outside = set()
    for dest, files in kwargs['data_files']:
        for f in files:
            path = (here / f).resolve()
            assert path.is_file(), f'{package}: data file {f} does not exist'
            if here not in path.parents:
                outside.add(path.parent.relative_to(REPO).as_posix())
    text = comments(SRC / package / 'setup.py')
    for directory in sorted(outside):
        assert f'{directory}/' in text and re.search(r'\b(install|installed)\b', text), (
            f'{package}/setup.py installs files from {directory}/ (outside the package) '
            f'without a comment saying why')


def test_interfaces_declare_what_they_use():
    """
    The parabot_interfaces package declares what it uses and owns its interface files.

    parabot_interfaces: every package of a field type and of find_package is a <depend>,
    and the interface files are the package's own.
    """
    deps = declared('parabot_interfaces', ('depend', 'build_depend'))
    cmake = (SRC / 'parabot_interfaces' / 'CMakeLists.txt').read_text()
    used = set(re.findall(r'find_package\((\w+)', cmake)) - {'ament_cmake'}
    for path in (SRC / 'parabot_interfaces').rglob('*.srv'):
        used |= set(re.findall(r'^\s*(\w+)/\w+', path.read_text(), re.M))
    for path in (SRC / 'parabot_interfaces').rglob('*.action'):
        used |= set(re.findall(r'^\s*(\w+)/\w+', path.read_text(), re.M))
    buildtool = declared('parabot_interfaces', ('buildtool_depend',))
    assert not used - deps - buildtool, f'undeclared: {sorted(used - deps - buildtool)}'
    assert '..' not in cmake, 'parabot_interfaces builds files from outside itself'
