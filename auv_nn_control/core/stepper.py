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
The controller's step from checked samples, and every policy around it; no ROS.

`Stepper` pairs the latest odom, accel (or Imu) and trajectory into steps and keeps the node's
safety rules (the node decodes, publishes and reports):

- Time base: odom stamps go through `auv_nn_control.core.supervisor.TimeBase`; a reset is an
  ERROR, and the step after it does not adapt.
- Inputs: `auv_nn_control.core.plausibility` rejects implausible steps (counted, no step).
- A step with dt <= 0 or dt > ``dt_max`` computes the wrench but skips adaptation; in real
  time a trajectory older than ``watchdog_timeout`` is stale and also skips it (its age is
  measured in odom stamps since it came, so a backlog of queued messages cannot hide it).
- Watchdog (`Supervisor`): real time, zero wrench and adaptation frozen when no fresh odom (or
  Imu for the imu source) came within ``watchdog_timeout`` of wall time; lock-step, an
  announced sensor dropout holds the last command until the last odom is older than
  ``watchdog_timeout`` in simulated time, then zero.  Control resumes on fresh odom.
- Acceleration source (`AccelSource`): a run-time change takes effect at the next step, with
  a fresh filter.
- Health: WARN while inputs were rejected within the last `DIAG_WINDOW` seconds (lifetime
  totals stay in the counts), ERROR while stale or after a time-base reset.

No NaN reaches a wrench.  Each method that can answer returns ``(t_ns, tau, output)``
(``output`` None for a zero or held wrench without telemetry) or None.
"""

from collections import deque
import math
import time
from typing import Any, Callable, Dict, Optional

from auv_nn_control.core.controllers import (
    ControllerConfig, desired_to_earth, LPNNController, make_controller)
from auv_nn_control.core.plausibility import Plausibility
from auv_nn_control.core.sensing import AccelSource, SensingError
from auv_nn_control.core.supervisor import RESET_SAMPLES, Supervisor, TimeBase
import numpy as np

__all__ = ['Stepper', 'COUNTS', 'DIAG_WINDOW', 'make_source']

#: Seconds (wall clock) a rejected input or a failure keeps the health at WARN (ERROR for a
#: time-base reset); the lifetime totals stay in the counts.
DIAG_WINDOW = 10.0
COUNTS = ('steps', 'rejected_nonfinite', 'rejected_frame', 'rejected_out_of_order',
          'rejected_implausible', 'rejected_time_jump', 'callback_errors', 'time_resets',
          'skipped_adaptation', 'watchdog_trips', 'saturated_steps', 'dropout_answers',
          'inactive_answers', 'imu_ok', 'source_switches')
_SOURCE_KEYS = ('accel_source', 'accel_filter_bandwidth', 'accel_filter_damping')
_INPUTS = ('odom', 'accel', 'trajectory', 'imu')
_NS = 1_000_000_000     # ns per s (int / int: the nearest float, as conversions.ns_to_sec)


def make_source(p: Dict[str, Any]) -> AccelSource:
    """Return the acceleration source of the parameters (ValueError if refused)."""
    try:
        return AccelSource(p['accel_source'], p['accel_filter_bandwidth'],
                           p['accel_filter_damping'])
    except SensingError as exc:
        raise ValueError(str(exc)) from None


class Stepper:
    """
    The controller with its inputs, time base, watchdog, acceleration source and counts.

    Parameters
    ----------
    p : dict
        The node's parameter values (`auv_nn_control.ros.controller_params`).
    config : ControllerConfig
        The law built from them.
    log : callable, optional
        ``log(level, text)`` with level ``info`` or ``error``.

    """

    def __init__(self, p: Dict[str, Any], config: ControllerConfig,
                 log: Optional[Callable[[str, str], None]] = None):
        self.p = p
        self.check = Plausibility(p)
        self.log = log or (lambda level, text: None)
        self.controller = make_controller(config)
        self.lockstep = p['mode'] == 'lockstep'
        self.counts = dict.fromkeys(COUNTS, 0)
        self.recent = deque(maxlen=4096)   # (monotonic, level, text) of recent events
        self.last_reject = self.last_error = ''
        self.frozen = False
        self.pending: Optional[ControllerConfig] = None
        self.sensing = make_source(p)
        self.sensing_pending = False
        self.supervisor = Supervisor(p['watchdog_timeout'])
        self.time = TimeBase()
        self.active = False
        self.resume_next = False        # the next step is the first after an activation
        #: ``early(t_ns, tau)``, optional: called with each step's wrench (a list of 6 floats)
        #: before the step adapts and assembles its output (the node publishes it there); the
        #: step returns as ever.
        self.early: Optional[Callable[[int, list], None]] = None
        self._clear()

    def _clear(self) -> None:
        self.odom = self.accel = self.traj = None   # (t_ns, arrays...)
        self.imu = None                 # (t_ns, f, omega) of the latest accepted Imu
        self.imu_last = self.odom_seen = self.traj_at = self.src_t = None
        self._earth = (None, None)      # (trajectory sample, its desired_to_earth)
        self._plausible = None          # the trajectory sample that passed self.check
        self.last_odom_wall = self.first_odom_wall = self.last_imu_wall = None
        self.time.last = self.time.chain = None
        self.started = False
        self.last_output = self.waiting = None  # waiting: lock-step (t_ns, since) of a tick
        self.tick = None                # lock-step: (t_ns, since) of the latest /clock tick

    def cleanup(self) -> None:
        """Clear the step state, the weights, the filter and the watchdog."""
        self.controller.reset()
        if isinstance(self.controller, LPNNController):
            self.controller.frozen = self.frozen
        self._clear()
        self.sensing.reset()
        self.supervisor.reset()

    def reset(self) -> None:
        """Clear the controller's state and the time base (the reset_weights service)."""
        self.controller.reset()
        self.time.last = self.time.chain = None

    def freeze(self, frozen: bool) -> None:
        """Freeze or run adaptation."""
        self.frozen = frozen
        if isinstance(self.controller, LPNNController):
            self.controller.frozen = frozen

    def set_params(self, p: Dict[str, Any], config: ControllerConfig) -> None:
        """Take new parameter values; the law changes at the next step."""
        old, self.p = self.p, p
        self.check, self._plausible = Plausibility(p), None
        self.pending = config
        if any(old[k] != p[k] for k in _SOURCE_KEYS):
            self.sensing_pending = True

    def apply_pending(self) -> None:
        """Reconfigure the law, or switch to another, from the pending configuration."""
        cfg, self.pending = self.pending, None
        if cfg.kind == self.controller.kind:
            self.controller.configure(cfg)
        else:
            self.log('info', f'switching law {self.controller.kind} -> {cfg.kind}')
            self.controller = make_controller(cfg)
            if isinstance(self.controller, LPNNController):
                self.controller.frozen = self.frozen

    # -- events -------------------------------------------------------------------------

    def reject(self, key: str, why: str) -> None:
        """Count a rejected input."""
        self.counts[key] += 1
        self.last_reject = why
        self.recent.append((time.monotonic(), 'warn', why))

    def failed(self, name: str, exc: BaseException) -> str:
        """Count a failed callback; a lost input sample is answered like a dropout."""
        self.counts['callback_errors'] += 1
        self.last_error = f'{name}: {type(exc).__name__}: {exc}'[:300]
        self.recent.append((time.monotonic(), 'warn', self.last_error))
        if name in _INPUTS:
            self.odom = None    # no step from it, the held command stays
        return self.last_error

    # -- inputs -------------------------------------------------------------------------

    def accept_odom(self, r):
        """Take ``(t_ns, eta, nu)`` on the time base; answer it if the step is complete."""
        if not self._on_time_base(r[0]):
            return None
        self.odom = r
        self.odom_seen = r[0]
        self.last_odom_wall = time.monotonic()
        if self.first_odom_wall is None:
            self.first_odom_wall = self.last_odom_wall
        return self.try_compute()

    def accept_accel(self, r):
        """Take ``(t_ns, nu_dot)``."""
        self.accel = r
        return self.try_compute()

    def accept_traj(self, r):
        """Take ``(t_ns, eta_d, nu_d, nu_dot_d)``; its age counts from the latest odom."""
        self.traj = r
        self.traj_at = self.odom_seen
        return self.try_compute()

    def accept_imu(self, r):
        """Take a checked Imu sample ``(t_ns, f, omega)`` unless out of order."""
        t_ns = r[0]
        if self.imu_last is not None and t_ns <= self.imu_last:
            self.reject('rejected_out_of_order', f'imu stamp {t_ns} ns <= last imu '
                        f'{self.imu_last} ns')
            return None
        self.imu_last = t_ns
        self.last_imu_wall = time.monotonic()
        self.imu = r
        self.counts['imu_ok'] += 1
        return self.try_compute()

    def _on_time_base(self, t_ns: int) -> bool:
        last = self.time.last
        verdict = self.time.check(t_ns, int(self.p['time_jump_max'] * 1e9))
        if verdict == 'ok':
            return True
        if verdict == 'reset':
            self.counts['time_resets'] += 1
            why = (f'time-base reset: odom stamps moved from {last / _NS:.9f} s to '
                   f'{t_ns / _NS:.9f} s ({RESET_SAMPLES} consistent samples)')
            self.recent.append((time.monotonic(), 'error', why))
            self.last_error = why
            self.log('error', why + '; the next step does not adapt')
            self.time.last = None
            return True
        if verdict == 'out_of_order':
            self.reject('rejected_out_of_order', f'odom stamp {t_ns} ns <= last step {last} ns')
        else:
            self.reject('rejected_time_jump', f'odom stamp {t_ns} ns jumps more than '
                        f'time_jump_max = {self.p["time_jump_max"]:g} s past the last step '
                        f'{last} ns')
        return False

    # -- the step -----------------------------------------------------------------------

    def try_compute(self):
        """Step once odom, acceleration and trajectory of one stamp are in (inactive: zero)."""
        o, a, d = self.odom, self.accel, self.traj
        if not self.active:
            return None if o is None else self.hold_zero(o[0])
        kind = self.p['accel_source'] if self.sensing_pending else self.sensing.kind
        m = self.imu if kind == 'imu' else a
        if o is None or d is None:
            return None
        if kind != 'estimate' and (m is None or m[0] != o[0]):
            return None
        if self.lockstep and d[0] != o[0]:
            return None
        t_ns = o[0]
        if self.time.last is not None and t_ns <= self.time.last:
            return None
        if self.sensing_pending:   # a run-time switch: a fresh filter from this step on
            self.sensing_pending = False
            self.sensing = make_source(self.p)
            self.src_t = None
            self.counts['source_switches'] += 1
        inputs = (o[1], o[2], self._nu_dot(t_ns, o, a, m), d[1], d[2], d[3])
        why = self.check(inputs, self._plausible is d)
        self.odom = None    # consumed: a failing step is not retried on the next message
        if why is not None:
            self.reject('rejected_implausible', why)
            return None
        self._plausible = d             # the trajectory sample passed: checked once
        return self.step(t_ns, *inputs, earth_d=self._earth_of(d))

    def _earth_of(self, d):
        """Return the desired motion of trajectory sample ``d`` in earth axes, converted once."""
        if self._earth[0] is not d:     # real time: one sample held over many steps
            self._earth = (d, desired_to_earth(d[1], d[2], d[3]))
        return self._earth[1]

    def _nu_dot(self, t_ns: int, o, a, m) -> np.ndarray:
        src = self.sensing
        if src.kind == 'topic':
            return a[1]
        if self.src_t is None or not self.src_t < t_ns:
            src.reset()
            dt = 0.0
        else:
            dt = (t_ns - self.src_t) * 1e-9
        self.src_t = t_ns
        if src.kind == 'imu':
            return src.update(dt, o[1], o[2], f=m[1], omega=m[2])
        return src.update(dt, o[1], o[2])

    def step(self, t_ns, eta, nu, nu_dot, eta_d, nu_d, nu_dot_d, earth_d=None):
        """
        Run the law on one step's inputs; return ``(t_ns, tau, output)``.

        ``earth_d``, optional: ``desired_to_earth(eta_d, nu_d, nu_dot_d)``, converted already.
        """
        if self.pending is not None:
            self.apply_pending()
        last = self.time.last
        dt = None if last is None else (t_ns - last) * 1e-9
        if self.supervisor.resume():
            self.log('info', 'odom is back; control resumed')
            dt = None
        if self.resume_next:            # first step after an activation: no dt across the pause
            self.resume_next = False
            dt = None
        if not self.lockstep:
            if self.traj_at is None or self.traj_at > t_ns:
                self.traj_at = t_ns
            if dt is not None and (t_ns - self.traj_at) * 1e-9 > self.p['watchdog_timeout']:
                dt = None   # compute on it, but do not adapt on it
                self.counts['skipped_adaptation'] += 1
        acted = self.controller.act(dt, eta, nu, nu_dot, eta_d, nu_d, nu_dot_d, earth_d)
        self.time.last = t_ns
        self.waiting = None
        self.started = True
        tau, values = acted.tau, acted.tau_values
        # A finite sum has finite terms; a non-finite one may be an overflow: look at each.
        if not math.isfinite(sum(values)) and not all(map(math.isfinite, values)):
            tau, values = np.zeros(6), [0.0] * 6
            self.reject('rejected_nonfinite', 'controller produced a non-finite wrench')
        counts = self.counts
        counts['steps'] += 1
        counts['saturated_steps'] += int(acted.saturated)
        self.supervisor.command(tau)
        if self.early is not None:
            self.early(t_ns, values)    # the wrench leaves before the adaptation
        out = self.controller.finish(acted)
        if dt is not None and not out.adapted:
            counts['skipped_adaptation'] += 1
        self.last_output = out
        return t_ns, tau, out

    def hold_zero(self, t_ns: int):
        """Inactive: answer the odom of ``t_ns`` with zero; no step, no adaptation."""
        self.odom = None
        self.time.last = t_ns
        self.waiting = None
        self.counts['inactive_answers'] += 1
        return t_ns, np.zeros(6), None

    def deactivate(self):
        """Zero wrench from now on: a tick still waiting is answered (real time: at once)."""
        self.active = False
        self.supervisor.resume()
        if self.odom is not None:       # a tick still waiting for its accel or trajectory
            return self.hold_zero(self.odom[0])
        if not self.lockstep:           # the plant holds the latest wrench until another
            return self.time.last or 0, np.zeros(6), None
        return None

    # -- dropouts and the watchdog ------------------------------------------------------

    def dropout(self, t_ns: int, topic: str):
        """Answer a lock-step sensor dropout at ``t_ns``: the held command, or zero if stale."""
        last = self.time.last
        if last is None or not last < t_ns <= last + int(self.p['time_jump_max'] * 1e9):
            self.reject('rejected_out_of_order', f'{topic} stamp {t_ns} ns does not follow '
                        f'the last step {last} ns')
            return None
        age = (t_ns - last) * 1e-9
        if self.supervisor.check(age, self.p['watchdog_timeout']):
            self.counts['watchdog_trips'] += 1
            self.log('error', f'no odom for {age:.3f} s of simulated time: zero wrench, '
                     'adaptation frozen')
        self.counts['dropout_answers'] += 1
        self.waiting = None
        return t_ns, (self.supervisor.hold() if self.active else np.zeros(6)), None

    def clock(self, t_ns: int) -> None:
        """Lock-step: note a /clock tick after the last step, to report it if overdue."""
        if self.time.last is not None and t_ns > self.time.last:
            self.tick = (t_ns, time.monotonic())

    def overdue(self, now: float, grace: float) -> Optional[str]:
        """Return why the inputs of a tick are late when first overdue by ``grace`` s."""
        tick = self.tick
        if tick is None:
            return None
        t_ns, seen = tick
        if self.time.last is not None and self.time.last >= t_ns:
            self.tick = None        # the inputs came and were answered
            return None
        if now - seen < grace or self.waiting is not None:
            return None
        # Lock-step waits however long it takes: a wall-clock grace never changes the result.
        self.waiting = tick
        return (f'lock-step: inputs of t = {t_ns / _NS:.6f} s not complete after {grace:g} s '
                'wall time; waiting')

    def watchdog(self, now: float) -> Optional[str]:
        """Real time: trip when no fresh odom (or Imu) came in time; return why, or None."""
        if self.last_odom_wall is None or not self.active:
            return None
        age, what = now - self.last_odom_wall, 'odom'
        if self.p['accel_source'] == 'imu':
            # An imu source without Imu is as blind as one without odometry.
            seen = self.last_imu_wall
            imu_age = now - (seen if seen is not None else self.first_odom_wall)
            if imu_age > age:
                age, what = imu_age, 'imu'
        timeout = self.p['watchdog_timeout']
        if age <= timeout or self.supervisor.stale or self.lockstep:
            return None     # lock-step: simulated time governs; the wall clock only reports
        self.supervisor.check(age, timeout)
        self.counts['watchdog_trips'] += 1
        return f'no {what} for {age:.3f} s (> {timeout:g} s): zero wrench, adaptation frozen'

    # -- health -------------------------------------------------------------------------

    def health(self, now: float, state: str, state_text: str):
        """Return ``(level, message, values)``, level ``ok``, ``warn`` or ``error``."""
        recent = self.recent
        while recent and now - recent[0][0] > DIAG_WINDOW:
            recent.popleft()
        values = {'law': self.controller.kind, 'mode': self.p['mode'],
                  'accel_source': self.sensing.kind, **self.counts,
                  'recent_events': len(recent), 'window_s': f'{DIAG_WINDOW:g}',
                  'frozen': self.frozen, 'last_reject': self.last_reject,
                  'last_error': self.last_error, 'lifecycle': state}
        seen = self.last_odom_wall
        if seen is not None:
            values['odom_age_s'] = f'{now - seen:.3f}'
        if isinstance(self.controller, LPNNController):
            values['weight_norm'] = f'{float(np.linalg.norm(self.controller.W)):.6g}'
            w_max = self.controller.config.adaptation.w_max
            values['w_max'] = 'off' if math.isinf(w_max) else f'{w_max:g}'
        return self._level(now, state_text) + (values,)

    def _level(self, now: float, state_text: str):
        recent = self.recent
        if self.supervisor.stale:
            return 'error', 'no fresh odom: zero wrench, adaptation frozen'
        errors = [e for e in recent if e[1] == 'error']
        if errors:
            return 'error', errors[-1][2]
        if not self.active:
            return ('warn' if recent else 'ok'), state_text
        if not self.started:
            return 'warn', 'waiting for odom, accel and trajectory'
        if recent:
            return 'warn', (f'{len(recent)} rejected inputs or failures in the last '
                            f'{DIAG_WINDOW:g} s; last: {recent[-1][2]}')
        waiting, seen = self.waiting, self.last_odom_wall
        if waiting is not None:
            return 'warn', (f'lock-step: waiting {now - waiting[1]:.3f} s (wall) for the '
                            f'inputs of t = {waiting[0] / _NS:.6f} s')
        if self.lockstep and seen is not None and now - seen > self.p['watchdog_timeout']:
            return 'warn', f'lock-step: no odom for {now - seen:.3f} s (wall); waiting'
        return 'ok', 'running'
