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
A scenario with each acceleration source, without and with sensor noise, at two rates.

``auv-nn sensing`` runs the numpy loop (`auv_nn_control.sim.simulation.run`) per rate, noise
level and source (lpnn), and pd with the same sensors as the reference, and writes a Markdown
table: the true x RMS (against the trajectory, not the noisy measurement), its ratio to the
``topic`` run and to pd's, the Fig. 3 NRMSE per actuated DOF, the peak |tau| and the chattering
index (`auv_nn_control.report.analysis.compute_kpis`, `uncertainty`, `approximation_error`).
A second table compares masked adaptation (design section 2.1) with adaptation on s, at the
lowest of the rates.
"""

import argparse
from dataclasses import replace
import math
from typing import List, Optional, Sequence

from auv_nn_control.report.analysis import (
    approximation_error, compute_kpis, recording_from_series, uncertainty)
from auv_nn_control.sim.scenario import load_scenario, Scenario
from auv_nn_control.sim.simulation import run
import numpy as np

__all__ = ['NOISE_LEVELS', 'SOURCES', 'measure', 'mask_rows', 'format_tables', 'register_cli']

SOURCES = ('topic', 'imu', 'estimate')
#: Sensor noise levels: white std per sample on the odometry and the acceleration topic
#: (position m, attitude rad, velocity m/s and rad/s, acceleration m/s^2 and rad/s^2), and
#: the IMU model (`auv_sim.sensors.IMU_SPECS`).
NOISE_LEVELS = {
    'none': ((0.0, 0.0, 0.0, 0.0), 'none'),
    'realistic': ((0.02, 0.002, 0.005, 0.02), 'xsens_mti_1'),
}
_DOF = ('x', 'y', 'z', 'roll', 'pitch', 'yaw')


def _true_error(data: dict) -> np.ndarray:
    e = data['eta'] - data['eta_d']
    e[:, 3:] = (e[:, 3:] + math.pi) % (2.0 * math.pi) - math.pi
    return e


def _row(sc: Scenario, kind: str, dt: float, duration: float, label: str) -> dict:
    """Run one case; return its KPIs on the true state."""
    r = run(sc, kind=kind, dt=dt, duration=duration)
    data = dict(r.data, e=_true_error(r.data))
    rec = recording_from_series(data, label, kind)
    k = compute_kpis(rec)
    act = np.flatnonzero(sc.controller.actuation_mask)
    nrmse = (approximation_error(uncertainty(rec, sc.controller.m_rb)) if kind == 'lpnn'
             else np.full(6, math.nan))
    return {'label': label, 'kind': kind, 'rate': 1.0 / dt, 'x_rms': float(k['rms'][0]),
            'pitch_rms': float(k['rms'][4]), 'nrmse': {_DOF[i]: float(nrmse[i]) for i in act},
            'tau_peak': {_DOF[i]: float(np.max(np.abs(data['tau'][:, i]))) for i in act},
            'chatter': {_DOF[i]: float(k['chattering'][i]) for i in act},
            'finite': bool(np.all(np.isfinite(data['eta'])))}


def measure(scenario: str = 'paper', rates: Sequence[float] = (1000.0, 100.0),
            duration: Optional[float] = None, sources: Sequence[str] = SOURCES,
            noises: Sequence[str] = tuple(NOISE_LEVELS)) -> List[dict]:
    """
    Return one row per (rate, noise, law/source): lpnn with each source, pd as the reference.

    Each row holds ``x_rms`` (m, true error), ``ratio_topic`` and ``ratio_pd`` (x RMS over that
    of the lpnn topic run and of the pd run with the same sensors and rate), ``nrmse``,
    ``tau_peak`` and ``chatter`` per actuated DOF.
    """
    base = load_scenario(scenario)
    duration = base.duration if duration is None else float(duration)
    rows = []
    for rate in rates:
        dt = 1.0 / float(rate)
        for noise in noises:
            std, imu = NOISE_LEVELS[noise]
            group = []
            for kind, source in [('pd', 'topic')] + [('lpnn', s) for s in sources]:
                sens = replace(base.sensing, accel_source=source, imu_noise=imu,
                               noise_std=std)
                row = _row(base.with_changes(sensing=sens), kind, dt, duration,
                           f'{kind} {source}')
                row.update(noise=noise, source=source)
                group.append(row)
            pd, topic = group[0], next((g for g in group if g['label'] == 'lpnn topic'), None)
            for g in group:
                g['ratio_pd'] = g['x_rms'] / pd['x_rms']
                g['ratio_topic'] = g['x_rms'] / topic['x_rms'] if topic else math.nan
            rows += group
    return rows


def mask_rows(scenarios: Sequence[str] = ('paper', 'paper_remus100_buoyant'),
              duration: Optional[float] = None, rate: Optional[float] = None) -> List[dict]:
    """Return masked against unmasked adaptation per scenario (its sensing; its rate default)."""
    out = []
    for name in scenarios:
        sc = load_scenario(name)
        for on in (False, True):
            a = replace(sc.controller.adaptation, mask_unactuated=on)
            r = run(sc.with_changes(controller=sc.controller.with_changes(adaptation=a)),
                    dt=None if rate is None else 1.0 / rate, duration=duration)
            d = r.data
            e = _true_error(d)
            late = d['t'] >= 0.5 * d['t'][-1]
            out.append({'scenario': name, 'masked': on,
                        'x_rms': float(np.sqrt(np.mean(e[:, 0] ** 2))),
                        'pitch_rms': float(np.sqrt(np.mean(e[:, 4] ** 2))),
                        'w_norms': d['weight_norms'][-1].tolist(),
                        'f_hat_z_rms': float(np.sqrt(np.mean(d['u_nn'][late, 2] ** 2))),
                        'max_abs_pitch': float(np.max(np.abs(d['eta'][:, 4])))})
    return out


def _g(v: float, fmt: str = '.4g') -> str:
    return '-' if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, fmt)


def format_tables(rows: List[dict], masks: List[dict], command: str) -> str:
    """Return the Markdown of `measure` and `mask_rows`."""
    dofs = list(rows[0]['nrmse']) if rows else []
    head = (['rate (Hz)', 'noise', 'law', 'source', 'x RMS (m)', 'x / topic', 'x / pd']
            + [f'Fig.3 NRMSE {d}' for d in dofs] + [f'peak tau {d}' for d in dofs]
            + [f'chatter {d}' for d in dofs])
    lines = [f'Command: `{command}`', '',
             '| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    for r in rows:
        cells = [f'{r["rate"]:g}', r['noise'], r['kind'], r['source'], _g(r['x_rms']),
                 _g(r['ratio_topic'], '.3f') if r['kind'] == 'lpnn' else '-',
                 _g(r['ratio_pd'], '.3f')]
        cells += [_g(r['nrmse'][d], '.3f') for d in dofs]
        cells += [_g(r['tau_peak'][d], '.3g') for d in dofs]
        cells += [_g(r['chatter'][d], '.3g') for d in dofs]
        lines.append('| ' + ' | '.join(cells) + ' |')
    if masks:
        lines += ['', '| scenario | masked | x RMS (m) | pitch RMS (rad) | ‖W[:, z]‖ end | '
                  '‖W[:, y]‖, ‖W[:, roll]‖ end | f_hat_z RMS last half (N) | '
                  'max abs pitch (rad) |', '|---|---|---|---|---|---|---|---|']
        for m in masks:
            w = m['w_norms']
            lines.append(f'| {m["scenario"]} | {"yes" if m["masked"] else "no"} | '
                         f'{_g(m["x_rms"])} | {_g(m["pitch_rms"])} | {_g(w[2])} | '
                         f'{_g(w[1])}, {_g(w[3])} | {_g(m["f_hat_z_rms"])} | '
                         f'{_g(m["max_abs_pitch"])} |')
    return '\n'.join(lines) + '\n'


def cmd_sensing(args: argparse.Namespace) -> int:
    """Run ``auv-nn sensing``."""
    import os
    from auv_nn_control.outputs import OutputDir
    try:
        rates = [float(x) for x in args.rates.split(',') if x.strip()]
    except ValueError:
        rates = []
    if not rates or any(not (0.0 < r <= 1e5) for r in rates):
        raise ValueError(f'--rates: must be rates in (0, 1e5] Hz, got {args.rates!r}')
    load_scenario(args.scenario)
    od = OutputDir(os.path.dirname(args.out) or '.', overwrite=args.overwrite)
    path = od.claim(os.path.basename(args.out))
    rows = measure(args.scenario, rates, args.duration)
    masks = [] if args.no_mask else mask_rows(duration=args.duration, rate=min(rates))
    cmd = (f'auv-nn sensing --scenario {args.scenario} --rates {args.rates}'
           + ('' if args.duration is None else f' --duration {args.duration:g}')
           + (' --no-mask' if args.no_mask else ''))
    text = format_tables(rows, masks, cmd)
    with open(path, 'w', encoding='utf-8') as f:
        f.write(text)
    od.done()
    print(text, end='')
    return 0


def register_cli(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``sensing`` sub-command to the ``auv-nn`` parser."""
    from auv_nn_control.cli import file_arguments, positive
    p = subparsers.add_parser(
        'sensing', help='the scenario with each acceleration source, noise level and rate',
        description='Run lpnn with each acceleration source (topic, imu, estimate) and pd, '
                    'without and with sensor noise, at each rate; write a Markdown table.')
    p.add_argument('--scenario', default='paper', help='shipped name or path (default: paper)')
    p.add_argument('--rates', default='1000,100', help='control rates, Hz (default: 1000,100)')
    p.add_argument('--duration', type=positive, help="run length, s (default: the scenario's)")
    p.add_argument('--no-mask', action='store_true',
                   help='skip the masked-against-unmasked adaptation table')
    file_arguments(p, default='out/sensing.md', what='Markdown file')
    p.set_defaults(func=cmd_sensing)
