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
The controller's weight services and warm start with hostile files: refused, old weights kept.

On f33b8e3 an empty file, meta that is a list, a structured dtype, a plain ``.npy`` or a header
claiming 1e12 elements raised out of the ``~/load_weights`` callback (the node died), complex
weights were loaded with the imaginary part dropped, ``save_weights`` onto a directory left a
``*.tmp.npz`` behind, and ``load_weights_on_start`` with such a file ended in a traceback.
"""

import io
import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import time
import zipfile

from auv_nn_control.core.basis import BASIS_LAYOUT, N_BASIS
from auv_nn_control.core.weights import FORMAT, save_weights
from auv_nn_control.ros.common import make_executor
from auv_nn_control.ros.controller_node import ControllerNode
import numpy as np
from numpy.lib import format as npy_format
import pytest
import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger
from test_controller_node import fresh_namespace

BIN = Path(sys.executable).parent
META = {'format': FORMAT, 'basis_layout': [list(x) for x in BASIS_LAYOUT],
        'n_basis': N_BASIS, 'vehicle': 'remus100_prestero',
        'dof': ['x', 'y', 'z', 'roll', 'pitch', 'yaw']}


def _npy(arr):
    buf = io.BytesIO()
    np.save(buf, arr, allow_pickle=False)
    return buf.getvalue()


def _npz(path, W=None, meta=None, raw_w=None):
    W = np.full((N_BASIS, 6), 0.25) if W is None else W
    meta_arr = np.array(json.dumps(META if meta is None else meta))
    with zipfile.ZipFile(path, 'w') as zf:
        zf.writestr('W.npy', _npy(W) if raw_w is None else raw_w)
        zf.writestr('meta.npy', _npy(meta_arr))
    return str(path)


def _hostile(tmp):
    (tmp / 'empty.npz').write_bytes(b'')
    np.save(tmp / 'plain.npy', np.zeros((N_BASIS, 6)))
    buf = io.BytesIO()
    npy_format.write_array_header_1_0(
        buf, {'descr': '<f8', 'fortran_order': False, 'shape': (10**6, 10**6)})
    huge = buf.getvalue() + bytes(64)
    return {
        'empty': str(tmp / 'empty.npz'),
        'meta_list': _npz(tmp / 'meta_list.npz', meta=[1, 2, 3]),
        'meta_string': _npz(tmp / 'meta_string.npz', meta='remus'),
        'structured': _npz(tmp / 'structured.npz',
                           W=np.zeros((N_BASIS, 6), dtype=[('a', '<f8')])),
        'plain_npy': str(tmp / 'plain.npy'),
        'huge_header': _npz(tmp / 'huge.npz', raw_w=huge),
        'complex': _npz(tmp / 'complex.npz', W=np.full((N_BASIS, 6), 1 + 1j)),
        'int': _npz(tmp / 'int.npz', W=np.ones((N_BASIS, 6), dtype=np.int64)),
        'bool': _npz(tmp / 'bool.npz', W=np.ones((N_BASIS, 6), dtype=bool)),
        'directory': str(tmp),
    }


class Harness:
    """A controller node and a client node in one Context, single-threaded."""

    def __init__(self, tmp_path, weights_file):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        ns = fresh_namespace()
        self.ctrl = ControllerNode(context=self.context, namespace=ns, parameter_overrides=[
            Parameter('weights_file', value=weights_file)])
        self.node = Node('weights_tester', context=self.context, namespace=ns)
        self.load = self.node.create_client(Trigger, 'controller/load_weights')
        self.save = self.node.create_client(Trigger, 'controller/save_weights')
        self.ex = make_executor(self.context, 'single')
        self.ex.add_node(self.ctrl)
        self.ex.add_node(self.node)

    def call(self, client, timeout=20.0):
        deadline = time.monotonic() + timeout
        while not client.service_is_ready() and time.monotonic() < deadline:
            self.ex.spin_once(timeout_sec=0.05)
        future = client.call_async(Trigger.Request())
        while not future.done() and time.monotonic() < deadline:
            self.ex.spin_once(timeout_sec=0.05)
        assert future.done(), 'service call timed out'
        return future.result()

    def close(self):
        self.ex.shutdown()
        self.ctrl.destroy_node()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


@pytest.fixture
def harness(tmp_path):
    h = Harness(tmp_path, str(tmp_path / 'good.npz'))
    yield h
    h.close()


def test_load_service_refuses_hostile_files_and_keeps_weights(harness, tmp_path):
    """Each hostile file is an unsuccessful answer naming the file; W stays as it was."""
    h = harness
    W0 = np.random.default_rng(5).standard_normal((N_BASIS, 6))
    save_weights(str(tmp_path / 'good.npz'), W0, 'remus100_prestero')
    r = h.call(h.load)
    assert r.success, r.message
    assert np.array_equal(h.ctrl.controller.W, W0)
    (tmp_path / 'hostile').mkdir()
    cases = _hostile(tmp_path / 'hostile')
    for case, path in cases.items():
        h.ctrl.set_parameters([Parameter('weights_file', value=path)])
        t0 = time.monotonic()
        r = h.call(h.load)
        assert not r.success, (case, r.message)
        assert path in r.message and '\n' not in r.message, (case, r.message)
        assert np.array_equal(h.ctrl.controller.W, W0), case
        assert time.monotonic() - t0 < 10.0, case
    # The node is alive and still loads a good file.
    h.ctrl.set_parameters([Parameter('weights_file', value=str(tmp_path / 'good.npz'))])
    assert h.call(h.load).success


def test_load_handler_is_bounded_for_a_zip_bomb(harness, tmp_path):
    """A 512 MB zip bomb is refused from its size: the handler returns at once (was 7.6 s)."""
    bomb = tmp_path / 'bomb.npz'
    with zipfile.ZipFile(bomb, 'w', compression=zipfile.ZIP_DEFLATED) as zf:
        with zf.open('W.npy', 'w', force_zip64=True) as f:
            block = bytes(1 << 20)
            for _ in range(512):
                f.write(block)
    h = harness
    h.ctrl.set_parameters([Parameter('weights_file', value=str(bomb))])
    t0 = time.monotonic()
    response = h.ctrl.weights.load(Trigger.Request(), Trigger.Response())
    elapsed = time.monotonic() - t0
    assert not response.success and str(bomb) in response.message
    assert elapsed < 1.0, f'{elapsed:.3f} s'


def test_save_onto_a_directory_refused_and_nothing_left(harness, tmp_path):
    """save_weights onto a directory: an unsuccessful answer, no temporary file anywhere."""
    h = harness
    target = tmp_path / 'target.npz'
    target.mkdir()
    h.ctrl.set_parameters([Parameter('weights_file', value=str(target))])
    r = h.call(h.save)
    assert not r.success and 'directory' in r.message, r.message
    assert sorted(os.listdir(tmp_path)) == ['target.npz']
    assert os.listdir(target) == []
    h.ctrl.set_parameters([Parameter('weights_file', value=str(tmp_path / 'w.npz'))])
    r = h.call(h.save)
    assert r.success, r.message
    assert sorted(os.listdir(tmp_path)) == ['target.npz', 'w.npz']


@pytest.mark.parametrize('case', ['empty', 'meta_list', 'plain_npy', 'complex'])
def test_load_on_start_refused_in_one_line(tmp_path, ros_env, case):
    """load_weights_on_start with a hostile file: one line naming the file, exit 2."""
    path = _hostile(tmp_path)[case]
    proc = subprocess.Popen(
        [str(BIN / 'controller_node'), '--ros-args', '-p', f'weights_file:={path}',
         '-p', 'load_weights_on_start:=true'], env=ros_env, cwd=tmp_path,
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        _, err = proc.communicate(timeout=30.0)
    except subprocess.TimeoutExpired:     # it started with these weights: a failure
        os.killpg(proc.pid, signal.SIGKILL)
        _, err = proc.communicate()
    lines = [line for line in err.splitlines() if line.strip()]
    assert proc.returncode == 2, lines
    assert len(lines) == 1 and lines[0].startswith('controller_node: error: '), lines
    assert 'load_weights_on_start' in lines[0] and path in lines[0], lines
