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
Open-loop re-evaluation of a bag through a controller, without rclpy.

The recorded odom, accel and trajectory are decoded as the controller node decodes them (the
`ReevalCodec` given, the node's codecs: `auv_nn_control.ros.reeval`), paired into steps as the
node pairs them (`align_steps`) and stepped as it steps (`open_loop`: ``dt`` from successive
stamps, None on the first step), so with the recorded parameters the wrench is the recorded one,
bit for bit. Open loop means the vehicle does not respond to the new wrench: e and s stay the
recorded ones; the wrench, the NN term and the weights change. What the bag cannot tell is not
replayed: parameter changes and service calls made during the run, and the node's wall-clock
watchdog (in lock-step it does not trip).
"""

from dataclasses import dataclass, field
from pathlib import Path
from typing import (
    Any, Callable, Dict, Iterable, Iterator, List, Optional, Protocol, Sequence, Tuple)

from auv_nn_control.bags.reading import bag_info, BagError, BagInfo, iter_raw
from auv_nn_control.bags.recording import BagWriter
from auv_nn_control.bags.replay import ReplayError
from auv_nn_control.core.controllers import Controller, ControlOutput
from auv_nn_control.core.telemetry import TelemetryGate
from auv_sim.yamlio import load_yaml_file, resolve, YamlError
import numpy as np

__all__ = ['INPUT_TYPES', 'LoopStep', 'ReevalCodec', 'ReevalResult', 'align_steps', 'find_topic',
           'open_loop', 'params_file_values', 'published_wrench', 'reeval']

#: The loop's topics that a re-evaluation reads, by name relative to the namespace.
INPUT_TYPES = {
    'odom': 'nav_msgs/msg/Odometry',
    'accel': 'geometry_msgs/msg/AccelStamped',
    'trajectory': 'trajectory_msgs/msg/MultiDOFJointTrajectory',
    'wrench': 'geometry_msgs/msg/WrenchStamped',
}
_INPUTS = ('odom', 'accel', 'trajectory')


@dataclass(frozen=True)
class LoopStep:
    """
    The controller inputs of one step, as the controller node holds them.

    Attributes
    ----------
    t_ns : int
        Stamp of the odometry (and of the wrench answering it), ns.
    eta, nu, nu_dot : ndarray, shape (6,)
        Measured pose (m, rad), body velocity (m/s, rad/s), body acceleration.
    eta_d, nu_d, nu_dot_d : ndarray, shape (6,)
        Desired pose, body velocity and body acceleration.

    """

    t_ns: int
    eta: np.ndarray
    nu: np.ndarray
    nu_dot: np.ndarray
    eta_d: np.ndarray
    nu_d: np.ndarray
    nu_dot_d: np.ndarray


def align_steps(odom: Iterable[Tuple[int, np.ndarray, np.ndarray]],
                accel: Iterable[Tuple[int, np.ndarray]],
                trajectory: Iterable[Tuple[int, np.ndarray, np.ndarray, np.ndarray]],
                lockstep: bool = True) -> List[LoopStep]:
    """
    Pair decoded ``(t_ns, ...)`` inputs into controller steps, in stamp order.

    In lock-step the node computes once it holds odom, accel and trajectory of one stamp; in
    real time once it holds odom and accel of one stamp, with the latest trajectory by stamp
    (none before the first trajectory). A stamp seen twice on a topic keeps the later message,
    as the node keeps the latest.
    """
    o = {int(r[0]): r for r in odom}
    a = {int(r[0]): r for r in accel}
    d = {int(r[0]): r for r in trajectory}
    d_stamps = sorted(d)
    steps = []
    j = -1
    for t in sorted(o):
        if t not in a:
            continue
        if lockstep:
            traj = d.get(t)
        else:
            while j + 1 < len(d_stamps) and d_stamps[j + 1] <= t:
                j += 1
            traj = d[d_stamps[j]] if j >= 0 else None
        if traj is None:
            continue
        steps.append(LoopStep(t, o[t][1], o[t][2], a[t][1], traj[1], traj[2], traj[3]))
    return steps


def published_wrench(out: ControlOutput) -> np.ndarray:
    """Return the wrench the controller node publishes: ``tau``, or zeros if not finite."""
    tau = out.tau
    return tau if np.all(np.isfinite(tau)) else np.zeros(6)


def open_loop(controller: Controller, steps: Sequence[LoopStep]
              ) -> Iterator[Tuple[LoopStep, Optional[float], ControlOutput]]:
    """Yield ``(step, dt, output)`` of a fresh controller run on recorded steps, dt None first."""
    last = None
    for st in steps:
        dt = None if last is None else (st.t_ns - last) * 1e-9
        out = controller.update(dt, st.eta, st.nu, st.nu_dot, st.eta_d, st.nu_d, st.nu_dot_d)
        last = st.t_ns
        yield st, dt, out


# --------------------------------------------------------------------------------------------
# Params files
# --------------------------------------------------------------------------------------------

def _flatten(d: Dict[str, Any], prefix: str = '') -> Dict[str, Any]:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f'{prefix}{k}.'))
        else:
            out[f'{prefix}{k}'] = v
    return out


def params_file_values(path: str, node_name: str = 'controller') -> Dict[str, Any]:
    """
    Return a node's parameters from a ROS 2 params file, flat (nested keys joined with ``.``).

    ``path`` is a file or the name of a shipped one (``config/params/<name>.yaml``). The
    sections ``/**``, namespaced names (``/ns/controller``) and the exact name apply in that
    order. ReplayError if the file cannot be read or has no section for the node.
    """
    try:
        path = resolve(path, 'params', 'params file')
        doc = load_yaml_file(path)
    except YamlError as exc:
        msg = str(exc)
        msg = msg[len(str(path)) + 2:] if msg.startswith(f'{path}: ') else msg
        raise ReplayError(f'{path}: cannot read params file: {msg}') from None
    if not isinstance(doc, dict):
        raise ReplayError(f'{path}: not a ROS 2 params file (no node: ros__parameters: map)')

    def rank(key: str) -> Optional[int]:
        key = str(key)
        if key == '/**':
            return 0
        if key.strip('/').split('/')[-1] == node_name:
            return 1 if key.strip('/') != node_name else 2
        return None

    sections = sorted((r, str(k)) for k in doc if (r := rank(k)) is not None)
    if not sections:
        raise ReplayError(f'{path}: no section for node {node_name!r} (sections: '
                          f'{", ".join(map(str, doc))})')
    values: Dict[str, Any] = {}
    for _, key in sections:
        body = doc[key]
        params = body.get('ros__parameters') if isinstance(body, dict) else None
        if not isinstance(params, dict):
            raise ReplayError(f'{path}: section {key}: no ros__parameters map')
        values.update(_flatten(params))
    return values


# --------------------------------------------------------------------------------------------
# Re-evaluation
# --------------------------------------------------------------------------------------------

class ReevalCodec(Protocol):
    """How the controller node decodes its inputs and encodes its outputs."""

    rejected: Dict[str, int]                     # inputs the node would reject, by reason
    telemetry_types: Sequence[Tuple[str, str]]   # (name under controller/, type)

    def decode(self, rel: str, data: bytes) -> Optional[tuple]:
        """Return the decoded ``odom``/``accel``/``trajectory`` row, or None if rejected."""

    def wrench(self, data: bytes) -> Tuple[int, np.ndarray]:
        """Return ``(t_ns, tau)`` of a recorded wrench."""

    def encode_wrench(self, t_ns: int, tau: np.ndarray) -> bytes:
        """Return the CDR bytes of the wrench published for a step."""

    def telemetry(self, t_ns: int, out: ControlOutput) -> Iterable[Tuple[str, bytes]]:
        """Yield ``(name, CDR bytes)`` of the telemetry of a step, in `telemetry_types` order."""

    def diagnostics(self, steps: int) -> bytes:
        """Return one /diagnostics message naming the law, so the analysis knows what ran."""


@dataclass
class ReevalResult:
    """
    Outcome of a re-evaluation.

    Attributes
    ----------
    out : pathlib.Path
        The new bag.
    steps : int
        Controller steps computed.
    rms_e : ndarray, shape (6,)
        RMS tracking error per DOF (m, rad): the recorded one, the loop being open.
    compared, identical : int
        Steps with a recorded wrench of the same stamp; of those, how many had the same wrench,
        bit for bit (float64 bit patterns).
    max_dtau : ndarray, shape (6,) or None
        Largest |new - recorded| wrench per DOF, N and N m; None without a recorded wrench.
    rejected : dict
        Input messages the node would have rejected, by reason.
    topics : dict
        Names in the bag: ``odom``, ``accel``, ``trajectory``, ``wrench``.
    values : dict
        The controller parameters used.

    """

    out: Path
    steps: int
    rms_e: np.ndarray
    compared: int = 0
    identical: int = 0
    max_dtau: Optional[np.ndarray] = None
    rejected: Dict[str, int] = field(default_factory=dict)
    topics: Dict[str, str] = field(default_factory=dict)
    values: Dict[str, Any] = field(default_factory=dict)


def find_topic(info: BagInfo, rel: str, required: bool = True) -> Optional[str]:
    """Return the bag's ``/rel``, else its one topic ending in ``/rel`` (as the analysis)."""
    name = '/' + rel
    if name not in info.topics:
        cands = sorted(n for n in info.topics if n.endswith(name))
        if len(cands) > 1:
            raise BagError(f'{info.path}: topic {rel} is ambiguous: {", ".join(cands)}')
        name = cands[0] if cands else None
    if name is None:
        if required:
            raise BagError(f'{info.path}: no {rel} topic to re-evaluate (the bag has: '
                           f'{", ".join(info.topics)})')
        return None
    msgtype = info.topics[name][0]
    if msgtype != INPUT_TYPES[rel]:
        raise BagError(f'{info.path}: topic {name} has type {msgtype}, expected '
                       f'{INPUT_TYPES[rel]}')
    return name


def _read_inputs(info: BagInfo, names: Dict[str, Optional[str]], codec: ReevalCodec):
    """Return the decoded inputs by name, the recorded wrench by stamp and the inputs' bytes."""
    rows: Dict[str, list] = {rel: [] for rel in _INPUTS}
    recorded: Dict[int, np.ndarray] = {}
    copies: List[Tuple[str, int, bytes]] = []
    by_name = {names[rel]: rel for rel in _INPUTS}
    wanted = [names[rel] for rel in _INPUTS] + ([names['wrench']] if names['wrench'] else [])
    for topic, t_ns, data in iter_raw(info.path, wanted):
        rel = by_name.get(topic)
        if rel is None:
            # The first wrench of a stamp answers that odom (a watchdog's zero wrench repeats
            # the last stamp).
            t_rec, tau_rec = codec.wrench(data)
            recorded.setdefault(t_rec, tau_rec)
            continue
        copies.append((topic, t_ns, data))
        r = codec.decode(rel, data)
        if r is not None:
            rows[rel].append(r)
    return rows, recorded, copies


def reeval(bag: str, out: str, controller: Controller, codec: ReevalCodec,
           lockstep: bool = True, decimation: int = 0, rate: float = 0.0,
           progress: Optional[Callable[[float], None]] = None) -> ReevalResult:
    """
    Re-run ``controller`` open loop on a bag's inputs and write a new bag.

    ``bag`` holds odom, accel and trajectory (``/name`` or one ``.../name`` each); ``out`` (must
    not exist) gets the copied inputs, the new wrench and the controller telemetry of the steps
    the node publishes it on (every ``decimation``-th step, 0: none, at most at ``rate`` Hz of
    the stamps, 0: no limit; `TelemetryGate`), in the node's topics, types and layouts.
    ``progress`` is called with the fraction done. BagError if the bag is unreadable or lacks
    an input.
    """
    info = bag_info(bag)
    names = {rel: find_topic(info, rel, rel != 'wrench') for rel in INPUT_TYPES}
    rows, recorded, copies = _read_inputs(info, names, codec)
    steps = align_steps(rows['odom'], rows['accel'], rows['trajectory'], lockstep=lockstep)
    if not steps:
        raise BagError(f'{info.path}: no step with odom, accel and trajectory of one stamp')
    ns = names['odom'][:-len('/odom')]
    errors, compared, identical = [], 0, 0
    dtau = np.zeros(6)
    gate = TelemetryGate()
    with BagWriter(out) as w:
        for rel in _INPUTS:
            w.add_topic(names[rel], INPUT_TYPES[rel])
        w.add_topic(f'{ns}/wrench', INPUT_TYPES['wrench'])
        for name, msgtype in codec.telemetry_types if decimation else ():
            w.add_topic(f'{ns}/controller/{name}', msgtype)
        for topic, t_ns, data in copies:
            w.write(topic, t_ns, data)
        for k, (st, _, o) in enumerate(open_loop(controller, steps), start=1):
            t = st.t_ns
            tau = published_wrench(o)
            w.write(f'{ns}/wrench', t, codec.encode_wrench(t, tau))
            errors.append(o.e)
            old = recorded.get(t)
            if old is not None:
                # Bit for bit: the same float64 bit patterns (CDR padding bytes are not data).
                compared += 1
                identical += int(old.tobytes() == np.asarray(tau, dtype=np.float64).tobytes())
                dtau = np.maximum(dtau, np.abs(tau - old))
            for name, data in (codec.telemetry(t, o) if decimation and gate.due(
                    k, t, rate, decimation) else ()):
                w.write(f'{ns}/controller/{name}', t, data)
            if progress is not None and (k % 100 == 0 or k == len(steps)):
                progress(k / len(steps))
        w.add_topic('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray')
        w.write('/diagnostics', steps[-1].t_ns, codec.diagnostics(len(steps)))
    e = np.array(errors)
    return ReevalResult(out=Path(out), steps=len(steps), rms_e=np.sqrt(np.mean(e * e, axis=0)),
                        compared=compared, identical=identical,
                        max_dtau=dtau if compared else None, rejected=dict(codec.rejected),
                        topics=dict(names))
