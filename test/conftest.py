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
Shared pytest set-up: keep ROS 2 discovery on this machine and on a per-run domain.

The variables are set at import time, before any test module imports rclpy, so nodes created
in-process and subprocesses started with the ``ros_env`` fixture see the same settings.  The
plant's compiled kernels are loaded (or compiled and cached) once per session, before any test
starts a plant node in a subprocess that would otherwise compile them itself.
"""

import os

import pytest

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
# Domain IDs 1..101 are valid on every platform; 0 is the default that other runs share.
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 101))


@pytest.fixture(scope='session', autouse=True)
def compiled_plant() -> None:
    """Compile the plant's kernels or load them from numba's cache (`auv_sim.fast.warm`)."""
    from auv_sim.fast import warm
    warm()


@pytest.fixture
def ros_env() -> dict:
    """
    Return an environment for subprocesses that run ROS 2 nodes.

    Returns
    -------
    dict
        Copy of ``os.environ`` with ``ROS_AUTOMATIC_DISCOVERY_RANGE`` and ``ROS_DOMAIN_ID`` set.

    """
    return dict(os.environ)
