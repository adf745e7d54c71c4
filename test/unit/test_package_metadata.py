# Copyright 2026 The auv_nn_control Authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
Check package.xml and CHANGELOG.rst against what the code imports (REP 2004 habits).

Every third-party module the package (nodes, tools, launch files) imports needs an
``exec_depend``, every one the tests import (or run, as flake8 and pydocstyle) a
``test_depend``, so that ``rosdep install`` brings them; a lint package no test uses must not
be declared.  The rosdep keys are those of ros/rosdistro ``rosdep/python.yaml`` and the Jazzy
distribution file.
"""

import ast
from pathlib import Path
import re
import sys
import xml.etree.ElementTree as ET

ROOT = Path(__file__).resolve().parents[2]
OWN = {'auv_nn_control', 'auv_sim'}
# Import name -> rosdep key, where they differ.  mcap has no key of its own: the pip key
# mcap-ros2-support installs it.
KEYS = {
    'numpy': 'python3-numpy',
    'numba': 'python3-numba',
    'yaml': 'python3-yaml',
    'matplotlib': 'python3-matplotlib',
    'mcap': 'mcap-ros2-support',
    'mcap_ros2': 'mcap-ros2-support',
    'rosbags': 'python3-rosbags-pip',
    'distributed': 'python3-distributed-pip',
    'pytest': 'python3-pytest',
    'hypothesis': 'python3-hypothesis',
}
# Tools the tests run as subprocesses or plugins, not through imports.
TEST_TOOLS = {
    'python3-pytest-timeout', 'python3-flake8', 'python3-flake8-blind-except',
    'python3-flake8-builtins', 'python3-flake8-class-newline', 'python3-flake8-comprehensions',
    'python3-flake8-deprecated', 'python3-flake8-import-order', 'python3-flake8-quotes',
    'pydocstyle',
}


def _manifest():
    return ET.parse(ROOT / 'package.xml').getroot()


def _deps(tag: str) -> set:
    return {e.text.strip() for e in _manifest().findall(tag)}


def imported_modules(paths) -> set:
    """
    Return the top-level names of the third-party modules that some files import.

    Parameters
    ----------
    paths : iterable of Path
        Python files.

    Returns
    -------
    set of str
        Top-level module names, without the standard library and this package's own.

    """
    names = set()
    for path in paths:
        tree = ast.parse(path.read_text(encoding='utf-8'))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names.update(a.name.split('.')[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split('.')[0])
    return {n for n in names if n not in sys.stdlib_module_names and n not in OWN}


def rosdep_key(module: str) -> str:
    """Return the rosdep key of an imported module (ROS packages keep their name)."""
    return KEYS.get(module, module)


def _sources(*tops: str) -> list:
    return sorted(p for top in tops for p in (ROOT / top).rglob('*.py'))


def test_manifest_fields():
    """Format 3, same version as setup.py, a url and an author besides the maintainer."""
    root = _manifest()
    assert root.get('format') == '3'
    version = root.findtext('version')
    assert re.search(rf"version='{re.escape(version)}'", (ROOT / 'setup.py').read_text())
    assert root.findall('url'), 'package.xml: no <url>'
    assert root.findall('author'), 'package.xml: no <author>'
    assert root.findtext('export/build_type') == 'ament_python'


def test_every_runtime_import_is_an_exec_depend():
    """Each third-party import of the package and its launch files has an exec_depend."""
    modules = imported_modules(_sources('auv_nn_control', 'auv_sim', 'launch'))
    assert {'rclpy', 'numpy', 'rosbags', 'mcap', 'launch', 'visualization_msgs'} <= modules
    missing = sorted({rosdep_key(m) for m in modules} - _deps('exec_depend'))
    assert not missing, f'package.xml lacks <exec_depend> for {missing}'


def test_test_depends_are_what_the_tests_use():
    """The tests' imports and tools are test_depends; no unused ament lint package is."""
    deps = _deps('test_depend')
    runtime = _deps('exec_depend')
    local = {p.stem for p in _sources('test')}       # a test importing another test module
    modules = imported_modules(_sources('test')) - local
    missing = sorted({rosdep_key(m) for m in modules} - deps - runtime)
    assert not missing, f'package.xml lacks <test_depend> for {missing}'
    assert TEST_TOOLS <= deps, sorted(TEST_TOOLS - deps)
    unused = sorted(d for d in deps if d.startswith('ament_') and d not in modules)
    assert not unused, f'test_depend on lint packages no test imports: {unused}'


def test_checker_flags_an_undeclared_import(tmp_path):
    """The import scan sees a new third-party import (so a missing depend would fail)."""
    f = tmp_path / 'mod.py'
    f.write_text('import os\nfrom scipy.linalg import expm\nimport auv_sim.hull\n')
    assert imported_modules([f]) == {'scipy'}


def test_changelog_in_ros_format():
    """CHANGELOG.rst: the catkin_pkg layout, a Forthcoming section and the released version."""
    text = (ROOT / 'CHANGELOG.rst').read_text(encoding='utf-8')
    lines = text.splitlines()
    title = 'Changelog for package auv_nn_control'
    assert lines[1] == title and set(lines[0]) == {'^'} and set(lines[2]) == {'^'}
    assert len(lines[0]) == len(title) == len(lines[2])
    version = _manifest().findtext('version')
    heads = [(lines[i], lines[i + 1]) for i in range(3, len(lines) - 1)
             if lines[i + 1] and set(lines[i + 1]) == {'-'}]
    assert heads[0][0] == 'Forthcoming'
    assert re.fullmatch(rf'{re.escape(version)} \(\d{{4}}-\d{{2}}-\d{{2}}\)', heads[1][0])
    assert all(len(h) == len(u) for h, u in heads)
