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

"""Plots of closed-loop runs (matplotlib, Agg backend: no display needed)."""

from typing import Sequence

import matplotlib
matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402, I100
import numpy as np  # noqa: E402, I100

__all__ = ['plot_run', 'plot_compare']

DOF_LABELS = ('x [m]', 'y [m]', 'z [m]', 'roll [rad]', 'pitch [rad]', 'yaw [rad]')
DOF_NAMES = ('x', 'y', 'z', 'roll', 'pitch', 'yaw')


def plot_run(data: dict, path: str, title: str = '') -> str:
    """
    Plot desired vs actual, tracking error, wrench and weight norms of one run into a PNG.

    ``data`` holds the series of `auv_nn_control.simulation.RunResult.data`.
    """
    t = data['t']
    fig, axes = plt.subplots(4, 3, figsize=(14, 11), constrained_layout=True)
    for i, ax in enumerate(axes[0]):
        j = [0, 2, 4][i]
        ax.plot(t, data['eta_d'][:, j], 'k--', lw=1, label='desired')
        ax.plot(t, data['eta'][:, j], lw=1, label='actual')
        ax.set_ylabel(DOF_LABELS[j])
        ax.legend(loc='best', fontsize=8)
    for i, ax in enumerate(axes[1]):
        j = [0, 2, 4][i]
        ax.plot(t, data['e'][:, j], lw=1)
        ax.set_ylabel(f'e_{DOF_NAMES[j]}')
    for i, ax in enumerate(axes[2]):
        j = [0, 4, 5][i]
        ax.plot(t, data['tau'][:, j], lw=0.8)
        ax.set_ylabel(['tau_x [N]', 'tau_theta [N m]', 'tau_psi [N m]'][i])
    ax = axes[3, 0]
    ax.plot(t, data['weight_norms'], lw=1)
    ax.set_ylabel('||W_hat[:, i]||')
    ax.legend(DOF_NAMES, fontsize=7, ncol=2)
    ax = axes[3, 1]
    ax.plot(t, np.linalg.norm(data['s'], axis=1), lw=1)
    ax.set_ylabel('||s||')
    ax = axes[3, 2]
    ax.plot(t, -data['u_nn'][:, 0], lw=1, label='x')
    ax.plot(t, -data['u_nn'][:, 4], lw=1, label='pitch')
    ax.set_ylabel('W_hat^T phi (NN estimate)')
    ax.legend(fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel('t [s]')
    fig.suptitle(title)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def plot_compare(runs: Sequence, path: str, title: str = '') -> str:
    """Plot x, z and pitch tracking errors of several runs on shared axes (paper Fig. 4)."""
    fig, axes = plt.subplots(3, 1, figsize=(10, 9), sharex=True, constrained_layout=True)
    for label, data in runs:
        for ax, j in zip(axes, (0, 2, 4)):
            ax.plot(data['t'], data['e'][:, j], lw=1, label=label)
    for ax, j in zip(axes, (0, 2, 4)):
        ax.set_ylabel(f'e_{DOF_NAMES[j]} {DOF_LABELS[j][DOF_LABELS[j].index("["):]}')
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8, ncol=3)
    axes[-1].set_xlabel('t [s]')
    fig.suptitle(title)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
