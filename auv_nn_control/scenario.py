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
Scenario files: one YAML file fixes the vehicle, plant set-up, trajectory and controller.

Layout (``config/scenarios/paper.yaml`` is the reference)::

    name, description, vehicle (a shipped name or a path), duration (s), dt (s)
    plant: {substeps, eta0, nu0, current: {v_c, sigma, time_constant, seed}}
    trajectory: {type: paper | hold | waypoints | helix, ...}
    controller: {kind, mass, inertia, lam, k_pd, k_rb, boundary, actuation_mask, tau_max,
                 dt_max, adaptation: {law, alpha, gamma, w_max, dead_zone,
                 freeze_on_saturation, method},
                 depth_by_pitch: {kp (rad/m), kd (rad s/m), pitch_max (rad)}}

Every error names the file and the key.  This module only parses; it builds the controller
config and the trajectory, never the plant's model.
"""

from dataclasses import dataclass, field, replace
import math
import os
from typing import Any, Mapping, Optional

from auv_nn_control.adaptation import AdaptationConfig
from auv_nn_control.controllers import ControllerConfig, ControllerError
from auv_nn_control.trajectories import make_trajectory, Trajectory
import numpy as np
import yaml

__all__ = [
    'Scenario', 'ScenarioError', 'load_scenario', 'scenario_from_dict', 'scenario_dir',
    'list_scenarios', 'controller_config_from_dict', 'config_dir',
]


class ScenarioError(ValueError):
    """A scenario file or value is invalid; the message names the file and key."""


@dataclass(frozen=True)
class Scenario:
    """A parsed, validated scenario."""

    name: str
    description: str
    vehicle: str
    duration: float
    dt: float
    substeps: int
    eta0: np.ndarray
    nu0: np.ndarray
    current: dict
    trajectory_spec: dict
    controller: ControllerConfig
    path: str = ''
    extra: dict = field(default_factory=dict)

    def trajectory(self) -> Trajectory:
        """Build a fresh trajectory object."""
        return make_trajectory(self.trajectory_spec, f'{self.path}: trajectory')

    def with_changes(self, **changes: Any) -> 'Scenario':
        """Return a copy with fields changed."""
        return replace(self, **changes)

    @property
    def steps(self) -> int:
        """Return the number of control steps."""
        return int(round(self.duration / self.dt))


def config_dir() -> str:
    """Return the package's config directory (source tree or installed share)."""
    here = os.path.dirname(os.path.abspath(__file__))
    candidates = [os.path.join(os.path.dirname(here), 'config')]
    try:
        from ament_index_python.packages import get_package_share_directory
        candidates.append(os.path.join(get_package_share_directory('auv_nn_control'), 'config'))
    except Exception:  # noqa: B902 - the ament index is optional
        pass
    for c in candidates:
        if os.path.isdir(os.path.join(c, 'scenarios')):
            return c
    raise ScenarioError(f'no config directory found (looked in {candidates})')


def scenario_dir() -> str:
    """Return the directory of the shipped scenarios."""
    return os.path.join(config_dir(), 'scenarios')


def list_scenarios() -> list:
    """Return the names of the shipped scenarios."""
    return sorted(f[:-5] for f in os.listdir(scenario_dir()) if f.endswith('.yaml'))


def read_yaml(path: str) -> dict:
    """Read a YAML mapping; a ScenarioError names the file on any problem."""
    try:
        with open(path, 'r', encoding='utf-8') as f:
            data = yaml.safe_load(f)
    except OSError as exc:
        raise ScenarioError(f'{path}: cannot read ({exc.strerror})') from exc
    except yaml.YAMLError as exc:
        raise ScenarioError(f'{path}: not valid YAML ({exc})') from exc
    if not isinstance(data, dict):
        raise ScenarioError(f'{path}: top level must be a mapping')
    return data


def load_scenario(name_or_path: str) -> Scenario:
    """Load a scenario by shipped name (``paper``) or path."""
    path = name_or_path
    if not os.path.isfile(path):
        path = os.path.join(scenario_dir(), name_or_path + '.yaml')
        if not os.path.isfile(path):
            raise ScenarioError(
                f'{name_or_path}: no such file and no shipped scenario of that name '
                f'(shipped: {", ".join(list_scenarios())})')
    return scenario_from_dict(read_yaml(path), path)


def _get(data: Mapping, key: str, where: str, default: Any = ...):
    node = data
    for part in key.split('.'):
        if not isinstance(node, Mapping) or part not in node:
            if default is ...:
                raise ScenarioError(f'{where}: key {key!r}: missing')
            return default
        node = node[part]
    return node


def _num(data, key, where, default=..., positive=False, integer=False) -> float:
    v = _get(data, key, where, default)
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ScenarioError(f'{where}: key {key!r}: must be a number, got {v!r}')
    if integer and int(v) != v:
        raise ScenarioError(f'{where}: key {key!r}: must be an integer, got {v!r}')
    if math.isnan(v) or (positive and not v > 0.0):
        raise ScenarioError(f'{where}: key {key!r}: must be > 0, got {v!r}')
    return v


def _vec(data, key, where, default=..., n=6) -> np.ndarray:
    v = _get(data, key, where, default)
    try:
        arr = np.array(v, dtype=float)
    except (TypeError, ValueError):
        arr = np.zeros(0)
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise ScenarioError(f'{where}: key {key!r}: must be {n} finite numbers, got {v!r}')
    return arr


_CONTROLLER_KEYS = {'kind', 'mass', 'inertia', 'lam', 'k_pd', 'k_rb', 'boundary',
                    'actuation_mask', 'tau_max', 'dt_max', 'adaptation', 'depth_by_pitch'}
_ADAPT_KEYS = {'law', 'alpha', 'gamma', 'w_max', 'dead_zone', 'freeze_on_saturation', 'method'}


def controller_config_from_dict(c: Mapping, where: str) -> ControllerConfig:
    """Build a ControllerConfig from a scenario's ``controller`` mapping."""
    if not isinstance(c, Mapping):
        raise ScenarioError(f"{where}: key 'controller': must be a mapping")
    unknown = set(c) - _CONTROLLER_KEYS
    if unknown:
        raise ScenarioError(f"{where}: key 'controller.{sorted(unknown)[0]}': unknown; "
                            f'allowed: {sorted(_CONTROLLER_KEYS)}')
    d = ControllerConfig()
    a = c.get('adaptation', {}) or {}
    unknown = set(a) - _ADAPT_KEYS
    if unknown:
        raise ScenarioError(f"{where}: key 'controller.adaptation.{sorted(unknown)[0]}': "
                            f'unknown; allowed: {sorted(_ADAPT_KEYS)}')
    da = AdaptationConfig()
    k = 'controller.'
    ka = {'controller': {'adaptation': a}}
    alpha = _num(ka, 'controller.adaptation.alpha', where, da.alpha)
    w_max = _num(ka, 'controller.adaptation.w_max', where, da.w_max)
    dead_zone = _num(ka, 'controller.adaptation.dead_zone', where, 0.0)
    try:
        gamma = a.get('gamma', da.gamma)
        adaptation = AdaptationConfig(
            law=a.get('law', da.law), alpha=alpha,
            gamma=np.array(gamma, dtype=float) if isinstance(gamma, list) else float(gamma),
            w_max=w_max, dead_zone=dead_zone,
            freeze_on_saturation=bool(a.get('freeze_on_saturation', False)),
            method=a.get('method', da.method))
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f'{where}: key controller.adaptation.{exc}') from exc
    root = {'controller': c}
    m = _num(root, k + 'mass', where, d.m_rb[0], positive=True)
    inertia = _vec(root, k + 'inertia', where, d.m_rb[3:], n=3)
    vecs = {name: _vec(root, k + name, where, getattr(d, name))
            for name in ('lam', 'k_pd', 'k_rb', 'boundary', 'actuation_mask', 'tau_max')}
    dt_max = _num(root, k + 'dt_max', where, d.dt_max, positive=True)
    dbp = c.get('depth_by_pitch') or {}
    if not isinstance(dbp, Mapping) or set(dbp) - {'kp', 'kd', 'pitch_max'}:
        raise ScenarioError(f"{where}: key 'controller.depth_by_pitch': must be a mapping with "
                            'kp, kd and pitch_max')
    depth = {
        'depth_kp': _num(root, k + 'depth_by_pitch.kp', where, 0.0),
        'depth_kd': _num(root, k + 'depth_by_pitch.kd', where, 0.0),
        'pitch_max': _num(root, k + 'depth_by_pitch.pitch_max', where, d.pitch_max,
                          positive=True),
    }
    try:
        return ControllerConfig(kind=c.get('kind', d.kind),
                                m_rb=np.concatenate(([m, m, m], inertia)),
                                adaptation=adaptation, dt_max=dt_max, **vecs, **depth)
    except ControllerError as exc:
        raise ScenarioError(f'{where}: key {k}{exc}') from exc


def scenario_from_dict(data: Mapping, where: str = '<dict>',
                       overrides: Optional[Mapping] = None) -> Scenario:
    """Build a validated Scenario from a mapping laid out like the shipped files."""
    name = _get(data, 'name', where)
    vehicle = _get(data, 'vehicle', where)
    if not isinstance(vehicle, str) or not vehicle:
        raise ScenarioError(f"{where}: key 'vehicle': must be a vehicle name or path")
    shipped = os.path.join(config_dir(), 'vehicles', vehicle + '.yaml')
    if not (os.path.isfile(vehicle) or os.path.isfile(shipped)):
        raise ScenarioError(f"{where}: key 'vehicle': {vehicle!r} is neither a file nor a "
                            'shipped vehicle')
    duration = _num(data, 'duration', where, positive=True)
    dt = _num(data, 'dt', where, positive=True)
    if dt > duration:
        raise ScenarioError(f"{where}: key 'dt': must not exceed duration ({duration})")
    substeps = int(_num(data, 'plant.substeps', where, 1, positive=True, integer=True))
    cur = _get(data, 'plant.current', where, {}) or {}
    current = {
        'v_c': _vec(cur, 'v_c', f'{where}: plant.current', [0.0, 0.0, 0.0], n=3).tolist(),
        'sigma': _num(cur, 'sigma', f'{where}: plant.current', 0.0),
        'time_constant': _num(cur, 'time_constant', f'{where}: plant.current', 30.0,
                              positive=True),
        'seed': int(_num(cur, 'seed', f'{where}: plant.current', 0, integer=True)),
    }
    if current['sigma'] < 0.0:
        raise ScenarioError(f"{where}: key 'plant.current.sigma': must be >= 0")
    traj = _get(data, 'trajectory', where)
    try:
        make_trajectory(traj, f'{where}: trajectory')
    except ValueError as exc:
        msg = str(exc)
        raise ScenarioError(msg if msg.startswith(where) else f'{where}: key {msg}') from exc
    controller = controller_config_from_dict(_get(data, 'controller', where), where)
    known = {'name', 'description', 'vehicle', 'duration', 'dt', 'plant', 'trajectory',
             'controller'}
    return Scenario(
        name=str(name), description=str(data.get('description', '')).strip(), vehicle=vehicle,
        duration=float(duration), dt=float(dt), substeps=substeps,
        eta0=_vec(data, 'plant.eta0', where, [0.0] * 6),
        nu0=_vec(data, 'plant.nu0', where, [0.0] * 6), current=current,
        trajectory_spec=dict(traj), controller=controller, path=where,
        extra={k: v for k, v in data.items() if k not in known})
