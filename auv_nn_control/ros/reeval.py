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
``auv-nn reeval``: a bag's inputs through a controller built as the controller node builds it.

The controller comes from ``CONTROLLER_PARAMS`` (defaults, then a params file, then overrides,
each checked by its rule); the messages are decoded and encoded with the node's codecs and
fallbacks (`NodeCodec`); the stepping and the new bag are `auv_nn_control.bags.reeval`.
"""

from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

from auv_nn_control.bags.reading import bag_info
from auv_nn_control.bags.reeval import params_file_values, reeval, ReevalResult
from auv_nn_control.bags.replay import ReplayError
from auv_nn_control.core.controllers import ControlOutput, LPNNController, make_controller
from auv_nn_control.core.weights import load_weights
from auv_nn_control.ros.common import OK
from auv_nn_control.ros.controller_params import config_from_params, CONTROLLER_PARAMS
from auv_nn_control.ros.conversions import (
    accel_codec, accel_to_array, array_codec, decode_odom, decode_trajectory, decode_vec6,
    MessageError, ns_to_sec, odom_codec, odom_to_arrays, stamp_to_ns, trajectory_codec,
    trajectory_to_arrays, twist_codec, wrench_codec)
from auv_nn_control.ros.interfaces import TELEMETRY_TOPICS, WEIGHTS_LAYOUT
from auv_nn_control.ros.parameters import check, spec_table
from auv_sim.yamlio import load_yaml_text, YamlError
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
import numpy as np
from rclpy.serialization import serialize_message

__all__ = ['NodeCodec', 'controller_values', 'reeval_bag', 'register_cli']

_PARAM_TABLE = spec_table(CONTROLLER_PARAMS)


def _set_values(sets: Sequence[str]) -> Dict[str, Any]:
    """Parse ``name=value`` overrides, the value in YAML as ``ros2 param set`` reads it."""
    parsed = {}
    for item in sets:
        name, sep, text = str(item).partition('=')
        name = name.strip()
        if not sep or not name:
            raise ReplayError(f'--set {item!r}: expected name=value')
        try:
            parsed[name] = load_yaml_text(text, where=f'--set {name}', max_bytes=4096,
                                          max_depth=4, max_nodes=1000)
        except YamlError as exc:
            raise ReplayError(str(exc)) from None
    return parsed


def controller_values(params_file: Optional[str] = None, node_name: str = 'controller',
                      params: Optional[Dict[str, Any]] = None, sets: Sequence[str] = (),
                      controller: Optional[str] = None) -> Dict[str, Any]:
    """
    Return every controller node parameter for a re-evaluation, checked.

    Precedence: defaults < ``params_file`` (section ``node_name``; its entries that are not
    controller parameters are ignored) < ``params`` < ``sets`` (``name=value``) <
    ``controller`` (the law). ValueError naming the parameter and where it came from if a
    value breaks its rule, a name is unknown, or ``config_from_params`` refuses the whole.
    """
    values = {s.name: s.default for s in CONTROLLER_PARAMS}
    layers: List[Tuple[str, Dict[str, Any], bool]] = []
    if params_file:
        layers.append((params_file, params_file_values(params_file, node_name), False))
    if params:
        layers.append(('params', dict(params), True))
    parsed = _set_values(sets)
    if parsed:
        layers.append(('--set', parsed, True))
    if controller is not None:
        layers.append(('--controller', {'controller': controller}, True))
    for where, layer, strict in layers:
        for name, value in layer.items():
            spec = _PARAM_TABLE.get(name)
            if spec is None:
                if strict:
                    raise ReplayError(f'{where}: unknown controller parameter {name!r} '
                                      f'(known: {", ".join(_PARAM_TABLE)})')
                continue
            try:
                values[name] = check(spec, value)
            except ValueError as exc:
                raise ReplayError(f'{where}: {exc}') from None
    try:
        config_from_params(dict(values))
    except ValueError as exc:
        raise ReplayError(f'controller parameters: {exc}') from None
    return values


class NodeCodec:
    """The controller node's message coding: raw codecs, then rclpy and the checked path."""

    telemetry_types = [(k.split('/', 1)[1], v) for k, v in TELEMETRY_TOPICS.items()]

    def __init__(self, values: Dict[str, Any], source: str = '') -> None:
        self.values, self.source = values, source
        self.world, self.body = world, body = values['world_frame'], values['body_frame']
        self.c_odom = odom_codec(world, body)
        self.c_accel = accel_codec(body)
        self.c_traj = trajectory_codec(world, body)
        self.c_wrench = wrench_codec(body)
        self.c_world, self.c_twist = wrench_codec(world), twist_codec(world)
        self.c_weights = array_codec(len(WEIGHTS_LAYOUT))
        self.rejected: Dict[str, int] = {}

    def _reject(self, why: str) -> None:
        self.rejected[why] = self.rejected.get(why, 0) + 1

    def decode(self, rel: str, data: bytes) -> Optional[tuple]:
        """Return the decoded ``odom``/``accel``/``trajectory`` row, or None if rejected."""
        try:
            r = getattr(self, '_' + rel)(data)
        except (MessageError, ValueError):
            self._reject(f'{rel}: non-finite' if rel == 'accel' else
                         f'{rel}: non-finite or malformed')
            return None
        if r is None:
            self._reject(f'{rel}: wrong frame')
        return r

    def _odom(self, data: bytes):
        r = decode_odom(self.c_odom, data)
        if r is not None:
            return r
        msg = self.c_odom.deserialize(data)
        if msg.header.frame_id != self.world or msg.child_frame_id != self.body:
            return None
        _, eta, nu = odom_to_arrays(msg)
        return stamp_to_ns(msg.header.stamp), eta, nu

    def _accel(self, data: bytes):
        r = decode_vec6(self.c_accel, data, 'geometry_msgs/AccelStamped.accel')
        if r is not None:
            return r
        msg = self.c_accel.deserialize(data)
        if msg.header.frame_id != self.body:
            return None
        return stamp_to_ns(msg.header.stamp), accel_to_array(msg)[1]

    def _trajectory(self, data: bytes):
        r = decode_trajectory(self.c_traj, data)
        if r is not None:
            return r
        msg = self.c_traj.deserialize(data)
        if msg.header.frame_id != self.world:
            return None
        _, eta_d, nu_d, nu_dot_d = trajectory_to_arrays(msg)
        return stamp_to_ns(msg.header.stamp), eta_d, nu_d, nu_dot_d

    def wrench(self, data: bytes) -> Tuple[int, np.ndarray]:
        """Return ``(t_ns, tau)`` of a recorded wrench."""
        r = self.c_wrench.decode(data)
        if r is not None:
            return r
        msg = self.c_wrench.deserialize(data)
        w = msg.wrench
        return stamp_to_ns(msg.header.stamp), np.array(
            [w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z])

    def encode_wrench(self, t_ns: int, tau: np.ndarray) -> bytes:
        """Return the CDR bytes of the wrench published for a step."""
        return self.c_wrench.encode(t_ns, tau)

    def telemetry(self, t: int, o: ControlOutput):
        """Yield ``(name, CDR bytes)`` of a step's telemetry, as the node publishes it."""
        yield 'u_ff', self.c_world.encode(t, o.u_ff)
        yield 'u_pd', self.c_world.encode(t, o.u_pd)
        yield 'u_nn', self.c_world.encode(t, o.u_nn)
        yield 'tau_cmd', self.c_wrench.encode(t, o.tau_cmd)
        yield 'error', self.c_twist.encode(t, o.e)
        yield 's', self.c_twist.encode(t, o.s)
        yield 'weights', self.c_weights.encode(None, [ns_to_sec(t)] + o.weight_norms.tolist()
                                               + [float(o.saturated), float(o.adapted)])

    def diagnostics(self, steps: int) -> bytes:
        """Return one /diagnostics message naming the law, so the analysis knows what ran."""
        v = self.values
        status = DiagnosticStatus(level=OK, name='auv_nn_control/reeval', message='open loop',
                                  hardware_id='auv-nn reeval')
        status.values = [KeyValue(key='law', value=str(v['controller'])),
                         KeyValue(key='vehicle', value=str(v['vehicle_name'])),
                         KeyValue(key='source_bag', value=str(self.source)),
                         KeyValue(key='steps', value=str(steps))]
        return serialize_message(DiagnosticArray(status=[status]))


def reeval_bag(bag: str, out: str, values: Optional[Dict[str, Any]] = None,
               progress=None) -> ReevalResult:
    """
    Re-evaluate a controller open loop on a bag's inputs into the new bag ``out``.

    ``values`` are controller parameters by name (all of `controller_values` or some; the others
    keep their defaults), checked again here. ValueError (one line) for an unreadable bag,
    missing topics or invalid parameters.
    """
    v = controller_values(params=values)
    ctrl = make_controller(config_from_params(v))
    if v['load_weights_on_start'] and isinstance(ctrl, LPNNController):
        ctrl.set_weights(load_weights(v['weights_file'], v['vehicle_name']))
    codec = NodeCodec(v, source=bag)
    decimation = int(v['telemetry_decimation']) if v['telemetry'] else 0
    res = reeval(bag, out, ctrl, codec, lockstep=v['mode'] == 'lockstep',
                 decimation=decimation, rate=v['telemetry_rate'], progress=progress)
    res.values = v
    return res


def _report(args, values: Dict[str, Any], res: ReevalResult, report: str) -> None:
    """Write the analysis report of the recorded and the re-evaluated bag."""
    from auv_nn_control.report import analysis
    recs = []
    try:
        recs.append(analysis.load_recording(args.bag, label='recorded'))
    except ValueError as exc:
        print(f'  (recorded bag not in the report: {exc})')
    recs.append(analysis.load_recording(str(res.out), label='reeval'))
    m_rb = [values['mass']] * 3 + list(values['inertia'])
    note = (f'Open-loop re-evaluation of `{args.bag}` into `{res.out}`: the recorded '
            'odometry drives the controller, so e and s are the recorded ones; the wrench, '
            'the NN term and the weights are re-computed.')
    analysis.write_report(recs, report, m_rb, title=f'auv-nn reeval: {args.bag}',
                          notes=[note], overwrite=args.overwrite)
    print(f'  report: {Path(report) / "report.md"}')


def cmd_reeval(args) -> int:
    """Re-evaluate a bag open loop and write the new bag (and the analysis report)."""
    from auv_nn_control.cli import progress_bar
    from auv_nn_control.outputs import OutputDir, prepare_bag_dir
    values = controller_values(args.params, args.node, sets=args.set or (),
                               controller=args.controller)
    bag_info(args.bag)                  # readable, before anything is written
    report = None if args.no_report else (args.report or f'{args.out}_report')
    if report is not None:
        OutputDir(report, overwrite=args.overwrite, what='--report').check(
            ['report.md', 'kpis.md', 'kpis.json'])
    prepare_bag_dir(args.out, overwrite=args.overwrite, what='--out')
    res = reeval_bag(args.bag, args.out, values,
                     progress=None if args.quiet else progress_bar('reeval (open loop)'))
    print(f'reeval: {res.steps} steps of {args.bag}, law {values["controller"]} -> {res.out}')
    from auv_sim.kinematics import DOF_NAMES as dofs, WRENCH_NAMES
    print('  RMS e (recorded, open loop): '
          + ', '.join(f'{n} {x:.4g}' for n, x in zip(dofs, res.rms_e)))
    if res.max_dtau is not None:
        print(f'  wrench vs recorded: {res.identical} of {res.compared} steps identical; max '
              '|d tau| ' + ', '.join(f'{n} {x:.4g}' for n, x in zip(
                  WRENCH_NAMES, res.max_dtau)))
    for why, n in sorted(res.rejected.items()):
        print(f'  rejected inputs: {why}: {n}')
    if report is not None:
        _report(args, values, res, report)
    return 0


def register_cli(sub) -> None:
    """Add ``auv-nn reeval`` to the sub-parsers ``sub``."""
    e = sub.add_parser('reeval', help="re-run a controller open loop on a bag's inputs")
    e.add_argument('bag', metavar='BAG', help='recorded bag (odom, accel, trajectory)')
    e.add_argument('--out', required=True, metavar='NEWBAG', help='new bag directory (must '
                   'not exist unless --overwrite)')
    e.add_argument('--overwrite', action='store_true', help='replace NEWBAG if it is a bag '
                   'written by this package, and report files of the same names')
    e.add_argument('--params', help='ROS 2 params file of the recorded run, a path or a '
                   'shipped name (e.g. paper for config/params/paper.yaml)')
    e.add_argument('--node', default='controller', help='params file section (default: '
                   'controller)')
    e.add_argument('--set', action='append', metavar='NAME=VALUE',
                   help='override a controller parameter (repeatable), e.g. '
                   'adaptation.alpha=0.1')
    e.add_argument('--controller', choices=('lpnn', 'smc', 'pd'), help='override the law')
    e.add_argument('--report', help='analysis report directory (default: NEWBAG_report)')
    e.add_argument('--no-report', action='store_true', help='write the bag only')
    e.add_argument('--quiet', action='store_true', help='no progress bar')
    e.set_defaults(func=cmd_reeval)
