"""Plot helpers: ``plot_x(ax, data, **style) -> artists``; the caller owns the figure.

`data` is a `dynamics.Trajectory` (a simulation, or a log read by `logs.load_log`): arrays t [s],
x [m], v [m/s], friction [N], stick (bool), the `events` and the `params` when known.
"""
import math
from typing import Any

import numpy as np

from ..analysis.motion import cycle_window, dissipated_energy, transition_phases
from ..dynamics import closed_form, OscillatorParams

PLOT_KINDS = ('phase', 'time', 'hysteresis', 'poincare', '3d')


def _segments(mask: np.ndarray) -> list[slice]:
    """Contiguous runs of True in `mask` as slices."""
    edges = np.flatnonzero(np.diff(np.concatenate(([0], mask.astype(int), [0]))))
    return [slice(a, b) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def plot_phase_portrait(ax, data: Any, overlay: bool = False, **style: Any) -> list:
    """Phase portrait x vs x': slip and stick drawn apart, transitions marked (Figs. 3, 6)."""
    artists = ax.plot(data.x, np.where(data.stick, np.nan, data.v),
                      **{'lw': 0.8, 'color': 'C0', 'label': 'slip', **style})
    stick_v = np.where(data.stick, data.v, np.nan)
    artists += ax.plot(data.x, stick_v, lw=2.0, color='C3', label='stick')
    for kind, marker, color in (('stick', 'o', 'C3'), ('slip', '^', 'C2')):
        ev = [e for e in data.events if e.kind == kind]
        if ev:
            artists.append(ax.scatter([e.x for e in ev], [e.v for e in ev], marker=marker,
                                      s=18, color=color, zorder=3, label=f'{kind} onset'))
    params = getattr(data, 'params', None)
    if overlay and params is not None:
        artists += plot_closed_form_overlay(ax, params)
    ax.set_xlabel('x [m]')
    ax.set_ylabel("x' [m/s]")
    ax.legend(loc='best', fontsize='small')
    return artists


def plot_closed_form_overlay(ax, params: OscillatorParams) -> list:
    """Gamma_s boundary (eq. 9) and the limit cycle chi_ss (eq. 11), where they apply."""
    if (not params.law_traits.closed_form or params.drive_amplitude != 0.0
            or params.base_velocity <= 0):
        return []
    cycle = closed_form.limit_cycle(params)
    x, v = cycle.points()
    artists = ax.plot(x, v, 'k--', lw=1.0, label='limit cycle (eq. 11)')
    theta = np.linspace(0, 2 * math.pi, 400)
    V = params.base_velocity / params.omega
    artists += ax.plot(params.kinetic_deflection + V * np.cos(theta),
                       params.base_velocity * np.sin(theta), ':', color='0.4', lw=1.0,
                       label=r'$\partial\Gamma_s$ (eq. 9)')
    return artists


def plot_time_histories(axes, data: Any, **style: Any) -> list:
    """x, x' and friction against time on three axes (Fig. 7)."""
    artists = []
    for ax, values, label in zip(axes, (data.x, data.v, data.friction),
                                 ('x [m]', "x' [m/s]", 'friction [N]'), strict=True):
        artists += ax.plot(data.t, values, **{'lw': 0.8, **style})
        for run in _segments(np.asarray(data.stick)):
            artists.append(ax.axvspan(data.t[run.start], data.t[run.stop - 1], color='C3',
                                      alpha=0.12, lw=0))
        ax.set_ylabel(label)
    axes[-1].set_xlabel('t [s]')
    return artists


def plot_hysteresis(ax, data: Any, **style: Any) -> list:
    """Friction plus restoring force against x over the last cycle (Fig. 8), with its energy."""
    params = getattr(data, 'params', None)
    k = params.stiffness if params is not None else 1.0
    window = cycle_window(data)
    m = np.ones(len(data.t), dtype=bool) if window is None else (
        (data.t >= window[0]) & (data.t <= window[1]))
    artists = ax.plot(data.x[m], data.friction[m] - k * data.x[m], **{'lw': 1.0, **style})
    if window is not None:
        energy = dissipated_energy(data, window)
        artists.append(ax.text(0.02, 0.95, f'dissipated per cycle: {energy:.4g} J',
                               transform=ax.transAxes, va='top', fontsize='small'))
    ax.set_xlabel('x [m]')
    ax.set_ylabel('friction + restoring force [N]')
    return artists


def plot_poincare(ax, data: Any, **style: Any) -> list:
    """The stick-slip transition points in (phase, x): the Poincare section of eq. (20)."""
    phase, x = transition_phases(data)
    artists = [ax.scatter(phase, x, s=10, **style)]
    ax.set_xlim(0, 2 * math.pi)
    ax.set_xlabel(r'$\phi = \Omega t$ mod $2\pi$ [rad]')
    ax.set_ylabel('x at stick -> slip [m]')
    return artists


def plot_phase_3d(ax, data: Any, **style: Any) -> list:
    """Trajectory in (x, x', phase) (Fig. 11, bottom); `ax` must be a 3-D axes."""
    params = getattr(data, 'params', None)
    omega_drive = params.drive_frequency if params is not None else 0.0
    phase = np.mod(omega_drive * data.t, 2 * math.pi) if omega_drive > 0 else data.t
    # Break the line where the phase wraps around.
    wrap = np.concatenate(([False], np.diff(phase) < 0))
    x = np.where(wrap, np.nan, data.x)
    artists = ax.plot(x, data.v, phase, **{'lw': 0.6, **style})
    ax.set_xlabel('$x$ [m]')
    ax.set_ylabel("$x'$ [m/s]")
    ax.set_zlabel(r'$\Omega t$ mod $2\pi$ [rad]' if omega_drive > 0 else '$t$ [s]')
    ax.set_box_aspect(None, zoom=0.85)  # room for the axis labels inside the panel
    return artists
