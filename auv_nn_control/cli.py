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
The ``auv-nn`` command line: one entry point for the user's jobs.

``simulate`` lives here, the other sub-commands are registered by their modules.  Bad input,
from the argparse types here or as a ValueError raised later, is one line
``auv-nn <command>: error: ...`` naming the argument and the rule, exit status 2.
"""

import argparse
import json
import math
import os
import sys
import time
from typing import Callable, List, Optional

__all__ = ['main', 'build_parser', 'CliError', 'number', 'positive', 'non_negative', 'integer',
           'output_arguments', 'file_arguments', 'dask_arguments', 'MAX_SIMULATE_STEPS']

#: Longest ``simulate`` run (control steps): its arrays take about 0.5 kB per step.
MAX_SIMULATE_STEPS = 10_000_000


class CliError(ValueError):
    """A command-line value breaks its rule; the message names the argument and the rule."""


class _UsageError(Exception):
    """Raised by the parsers instead of printing the usage and exiting."""

    def __init__(self, prog: str, message: str):
        super().__init__(message)
        self.prog, self.message = prog, message


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors become one line (printed by `main`), not usage + exit."""

    def error(self, message):
        raise _UsageError(self.prog, message)


def _rule(low, high, low_open: bool, fmt: str) -> str:
    return ' and '.join(([f'{">" if low_open else ">="} {low:{fmt}}'] if low is not None else [])
                        + ([f'<= {high:{fmt}}'] if high is not None else []))


def number(low: Optional[float] = None, high: Optional[float] = None, low_open: bool = False,
           name: str = 'number') -> Callable[[str], float]:
    """Return an argparse type: a finite float in [low, high] (low exclusive with low_open)."""
    def convert(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f'must be a number, got {text!r}') from None
        if (not math.isfinite(v) or (low is not None and (v <= low if low_open else v < low))
                or (high is not None and v > high)):
            rule = _rule(low, high, low_open, 'g') or 'finite'
            raise argparse.ArgumentTypeError(f'must be a finite number {rule}, got {text}')
        return v
    convert.__name__ = name
    return convert


def positive(text: str) -> float:
    """Argparse type: a finite number > 0."""
    return number(0.0, low_open=True, name='positive')(text)


def non_negative(text: str) -> float:
    """Argparse type: a finite number >= 0."""
    return number(0.0, name='non_negative')(text)


def integer(low: Optional[int] = None, high: Optional[int] = None) -> Callable[[str], int]:
    """Return an argparse type: an integer in [low, high]."""
    def convert(text: str) -> int:
        try:
            v = int(text, 10)
        except ValueError:
            raise argparse.ArgumentTypeError(f'must be an integer, got {text!r}') from None
        if (low is not None and v < low) or (high is not None and v > high):
            raise argparse.ArgumentTypeError(
                f'must be an integer {_rule(low, high, False, "")}, got {text}')
        return v
    convert.__name__ = 'integer'
    return convert


def progress_bar(label: str) -> Callable[[float], None]:
    """Return a callback that redraws a one-line progress bar with the time left on stderr."""
    last, t0 = [-1], time.perf_counter()

    def cb(frac: float) -> None:
        pct = int(frac * 100)
        if pct == last[0]:
            return
        last[0] = pct
        n = int(frac * 30)
        elapsed = time.perf_counter() - t0
        left = f' {elapsed * (1.0 - frac) / frac:4.0f} s left' if 0 < frac < 1 else ''
        sys.stderr.write(f'\r{label:<18} [{"#" * n}{"." * (30 - n)}] {frac * 100:5.1f} %{left}')
        if frac >= 1.0:
            sys.stderr.write('\n')
        sys.stderr.flush()
    return cb


def format_table(rows: List[dict]) -> str:
    """Format compare rows as a Markdown table."""
    from auv_nn_control.sim.simulation import DOF_NAMES
    rms, peak, idx = ('x', 'z', 'pitch', 'yaw'), ('x', 'z', 'pitch'), DOF_NAMES.index
    head = (['law', 'rate'] + [f'RMS e_{d}' for d in rms] + [f'max e_{d}' for d in peak]
            + ['peak tau_x', 'peak tau_th', 'peak tau_psi', '||W||_F', 'sat %'])
    lines = ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    for r in rows:
        cells = [r['kind'], f'{1.0 / r["dt"]:.0f} Hz']
        cells += [f'{r["rms"][idx(d)]:.4g}' for d in rms]
        cells += [f'{r["max"][idx(d)]:.4g}' for d in peak]
        cells += [f'{r["tau_peak"][j]:.4g}' for j in (0, 4, 5)]
        cells += [f'{r["w_norm"]:.4g}', f'{100 * r["saturated_fraction"]:.1f}']
        lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def _simulate_plan(args, sc) -> tuple:
    """Check the options of ``simulate`` against the scenario; return (kinds, rates, duration)."""
    from auv_nn_control.sim.compare import parse_rates
    from auv_sim.vehicle import load_vehicle
    load_vehicle(sc.vehicle)
    if args.compare:
        kinds = [k.strip() for k in args.laws.split(',') if k.strip()]
        bad = [k for k in kinds if k not in ('lpnn', 'smc', 'pd')]
        if not kinds or bad or len(set(kinds)) != len(kinds):
            raise CliError(f'--laws: must be distinct laws of pd, smc, lpnn, got {args.laws!r}')
        rates = parse_rates(args.rates)
    else:
        kinds = [args.controller or sc.controller.kind]
        rates = [1.0 / (args.dt if args.dt is not None else sc.dt)]
    duration = args.duration if args.duration is not None else sc.duration
    for rate in rates:
        dt = 1.0 / rate
        which = '--rates' if args.compare else ('--dt' if args.dt is not None else 'dt')
        if dt > duration:
            raise CliError(f'{which}: the control period {dt:g} s must not exceed the duration '
                           f'{duration:g} s')
        if duration / dt > MAX_SIMULATE_STEPS:
            raise CliError(f'--duration: {duration:g} s at {rate:g} Hz is more than '
                           f'{MAX_SIMULATE_STEPS} control steps')
    if args.settle >= duration:
        raise CliError(f'--settle: must be less than the duration {duration:g} s, got '
                       f'{args.settle:g}')
    return kinds, rates, duration


def cmd_simulate(args) -> int:
    """Run a scenario in pure numpy; with --compare, run every law at every rate."""
    from auv_nn_control.outputs import OutputDir
    from auv_nn_control.report.plots import plot_compare, plot_run
    from auv_nn_control.sim.scenario import load_scenario
    from auv_nn_control.sim.simulation import metrics, run
    sc = load_scenario(args.scenario)
    kinds, rates, duration = _simulate_plan(args, sc)
    out = OutputDir(args.out, overwrite=args.overwrite)
    stems = {(rate, kind): f'{sc.name}_{kind}_{rate:.0f}hz' for rate in rates for kind in kinds}
    names = [stem + ext for stem in stems.values() for ext in ('.npz', '.png')]
    names += [f'{sc.name}_table.md', f'{sc.name}_metrics.json']
    if len(stems) > 1:
        names.append(f'{sc.name}_compare.png')
    out.check(names)
    rows, runs = [], []
    for rate in rates:
        for kind in kinds:
            label = f'{kind} {rate:.0f} Hz'
            res = run(sc, kind=kind, dt=1.0 / rate, duration=duration,
                      progress=None if args.quiet else progress_bar(label))
            m = metrics(res, settle=args.settle)
            m['rate_hz'] = rate
            rows.append(m)
            runs.append((label, res.data))
            stem = stems[(rate, kind)]
            res.save_npz(out.claim(stem + '.npz'))
            plot_run(res.data, out.claim(stem + '.png'), title=f'{sc.name}: {label}', law=kind)
    if len(runs) > 1:
        plot_compare(runs, out.claim(f'{sc.name}_compare.png'),
                     title=f'{sc.name}: tracking errors (cf. paper Fig. 4)')
    table = format_table(rows)
    with open(out.claim(f'{sc.name}_table.md'), 'w', encoding='utf-8') as f:
        f.write(table + '\n')
    with open(out.claim(f'{sc.name}_metrics.json'), 'w', encoding='utf-8') as f:
        json.dump(rows, f, indent=2)
    out.done()
    print(f'scenario {sc.name}: vehicle {sc.vehicle}, {duration:g} s, '
          f'errors after t = {args.settle:g} s')
    print(table)
    print(f'wrote {args.out}/')
    return 0


def output_arguments(p, out: str, what: str = 'output directory') -> None:
    """Add ``--out`` (a report directory), ``--overwrite`` and ``--quiet``."""
    p.add_argument('--out', default=out, help=f'{what} (files this command wrote there before '
                   'are replaced, no other file)')
    p.add_argument('--overwrite', action='store_true',
                   help='also replace files of the same names that auv-nn did not write')
    p.add_argument('--quiet', action='store_true', help='no progress bar')


def file_arguments(p, flag: str = '--out', default=None, what: str = 'file to write') -> None:
    """Add ``flag`` (one output file, replaced only if auv-nn wrote it) and ``--overwrite``."""
    p.add_argument(flag, metavar='FILE', default=default,
                   help=f'{what} (a file auv-nn did not write there is not replaced)')
    p.add_argument('--overwrite', action='store_true',
                   help=f'replace {flag} even if auv-nn did not write it')


def dask_arguments(p, chunk_size: int, chunk_help: str) -> None:
    """Add ``--workers``, ``--scheduler`` and ``--chunk-size`` of the Dask back end."""
    p.add_argument('--workers', type=integer(1, 1024), default=os.cpu_count() or 1,
                   help='local Dask worker processes (default: the number of CPUs; 1: here)')
    p.add_argument('--scheduler', metavar='tcp://HOST:PORT', help='run on this Dask scheduler')
    p.add_argument('--chunk-size', type=integer(1, 1_000_000), default=chunk_size,
                   help=f'{chunk_help} (default: {chunk_size}); results do not depend on it')


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser of ``auv-nn``."""
    p = _Parser(prog='auv-nn', description=__doc__.strip().splitlines()[0])
    sub = p.add_subparsers(dest='command', required=True)
    s = sub.add_parser('simulate', help='run a scenario in pure numpy')
    s.add_argument('--scenario', default='paper', help='shipped name or path (default: paper)')
    s.add_argument('--controller', choices=('lpnn', 'smc', 'pd'), help='override the law')
    s.add_argument('--dt', type=positive, help='override the control period, s (> 0)')
    s.add_argument('--duration', type=positive, help='override the duration, s (> 0)')
    s.add_argument('--compare', action='store_true', help='run every law at every rate')
    s.add_argument('--laws', default='pd,smc,lpnn', help='laws for --compare')
    s.add_argument('--rates', default='1000,100', help='control rates (Hz) for --compare')
    s.add_argument('--settle', type=non_negative, default=0.0,
                   help='skip this many s in the stats (>= 0, less than the duration)')
    output_arguments(s, 'out/simulate')
    s.set_defaults(func=cmd_simulate)
    for register in _commands():
        register(sub)
    return p


def _commands() -> list:
    """Return the register functions of the other sub-commands; a broken import fails loudly."""
    from auv_nn_control.bags.commands import register_cli as bag
    from auv_nn_control.bench.numeric import register_cli as bench
    from auv_nn_control.report.analysis import register_cli as analyze
    from auv_nn_control.ros.compare import register_cli as compare
    from auv_nn_control.ros.demo import register_cli as demo
    from auv_nn_control.ros.docs import register_cli as docs
    from auv_nn_control.ros.reeval import register_cli as reeval
    from auv_nn_control.ros.replay_cli import register_cli as replay
    from auv_nn_control.sim.montecarlo import register_cli as montecarlo
    from auv_nn_control.sim.sensing_study import register_cli as sensing
    from auv_nn_control.sim.tune import register_cli as tune
    return [demo, docs, analyze, bench, montecarlo, tune, sensing, compare, replay, reeval, bag]


def main(argv: Optional[List[str]] = None) -> int:
    """Run ``auv-nn``; bad input is one line on stderr and exit status 2."""
    parser = build_parser()
    try:
        args, extra = parser.parse_known_args(argv)
    except _UsageError as exc:
        print(f'{exc.prog}: error: {exc.message}', file=sys.stderr)
        return 2
    except SystemExit as exc:          # --help
        return exc.code if isinstance(exc.code, int) else 0
    command = ' '.join(x for x in (args.command, getattr(args, 'bag_command', None)) if x)
    if extra:
        print(f'auv-nn {command}: error: unrecognized arguments: {" ".join(extra)}',
              file=sys.stderr)
        return 2
    try:
        return args.func(args)
    except (ValueError, OSError) as exc:  # OSError: a path the user gave cannot be used
        if os.environ.get('AUV_NN_DEBUG'):
            raise
        if isinstance(exc, OSError):
            msg = (f'{exc.filename}: ' if exc.filename else '') + str(exc.strerror or exc)
        else:
            msg = ' '.join(str(exc).split()) or type(exc).__name__
        print(f'auv-nn {command}: error: {msg}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f'auv-nn {command}: interrupted', file=sys.stderr)
        return 130


if __name__ == '__main__':
    sys.exit(main())
