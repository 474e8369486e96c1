"""friction_osc_figures: regenerate the paper's Figs. 3-11 (and the LuGre experiments).

u0 = Fn/k = 1 m and omega = 1 rad/s are used where the paper leaves them out (m = k = Fn = 1);
every figure says so. Where the package's result differs from the paper, README.md says where.
"""
import argparse
import json
import math
import os
import sys
import time
from typing import Optional

import numpy as np

from .analysis import bifurcation_diagram, critical_base_velocity_numeric, orbit_period
from .analysis.motion import cycle_window, dissipated_energy
from .dynamics import closed_form, ExitCode, kernel, make_law, OscillatorParams, simulate
from .plotting import plot_hysteresis, plot_phase_3d, plot_phase_portrait
from .presets import ASSUMED, FIG10, FIG11_ETAS, FIG78

#: The compiled switch-model kernel for the long sweeps when numba is installed.
KERNEL = 'numba' if kernel.available() else 'python'


def _figure(rows: int, cols: int, title: str, size=(10, 4), **kw):
    from matplotlib.figure import Figure
    fig = Figure(figsize=size, layout='constrained')
    axes = fig.subplots(rows, cols, squeeze=False, **kw)
    fig.suptitle(f'{title}\n{ASSUMED}', fontsize='small')
    return fig, axes


def fig3_4(out: str) -> dict:
    """Coulomb, moving base: phase portraits; x_max and stick duration vs v0 (eqs. 11-14)."""
    p = OscillatorParams(mu_static=1.0, mu_kinetic=0.8, base_velocity=0.5)
    fig, axes = _figure(1, 3, "Figs. 3-4: Coulomb's law, moving base (mu_s=1, mu_k=0.8)",
                        size=(13, 4))
    traj = simulate(p, 40.0, x0=2.5, xdot0=0.0, method='event', sample_dt=0.005)
    plot_phase_portrait(axes[0, 0], traj, overlay=True)
    axes[0, 0].set_title('P0 = (2.5 m, 0): transient to the limit cycle', fontsize='small')
    x0, xdot0 = 1.5, 0.0
    v_star = closed_form.critical_base_velocity(p, x0, xdot0)
    speeds = np.linspace(0.05, 1.2, 47)
    x_max, stick = [], []
    for v0 in speeds:
        q = p.replace(base_velocity=float(v0))
        tr = simulate(q, 60.0, x0=x0, xdot0=xdot0, method='event', sample_dt=0.002)
        x_max.append(tr.x[tr.t > 30.0].max())
        ev = tr.events
        pairs = [b.t - a.t for a, b in zip(ev, ev[1:], strict=False)
                 if a.kind == 'stick' and b.kind == 'slip']
        stick.append(pairs[-1] if pairs else 0.0)
    fine = np.linspace(0.05, 1.2, 400)
    cf_x = [closed_form.max_displacement(p.replace(base_velocity=float(v)), x0, xdot0)
            for v in fine]
    cf_st = [closed_form.steady_stick_duration(p.replace(base_velocity=float(v)))
             if v < v_star else 0.0 for v in fine]
    axes[0, 1].plot(fine, cf_x, 'k-', lw=1, label='closed form (sec. 3.1.2)')
    axes[0, 1].plot(speeds, x_max, 'o', ms=3, label='event engine')
    axes[0, 2].plot(fine, cf_st, 'k-', lw=1, label='eq. (12)')
    axes[0, 2].plot(speeds, stick, 'o', ms=3, label='event engine')
    for ax, label in ((axes[0, 1], 'x_max [m]'), (axes[0, 2], 'stick duration [s]')):
        ax.axvline(v_star, color='0.5', ls=':', label=f'v0* = {v_star:.3f} m/s (eq. 14)')
        ax.set_xlabel('v0 [m/s]')
        ax.set_ylabel(label)
        ax.legend(fontsize='small')
        ax.set_title(f'P0 = ({x0} m, {xdot0} m/s)', fontsize='small')
    fig.savefig(os.path.join(out, 'fig03_04_coulomb_moving_base.png'), dpi=90)
    return {'v0_star': v_star}


def _steady_stick(traj) -> float:
    ev = traj.events
    pairs = [b.t - a.t for a, b in zip(ev, ev[1:], strict=False)
             if a.kind == 'stick' and b.kind == 'slip']
    return pairs[-1] if pairs else 0.0


def fig5_6(out: str) -> dict:
    """Negative slope: x_max and stick duration vs v0 for several decays; critical v0 vs decay."""
    base = OscillatorParams(mu_static=1.0, mu_kinetic=0.8, friction_law='exponential')
    fig, axes = _figure(1, 3, 'Figs. 5-6: negative-slope law, moving base (mu_s=1, mu_k=0.8)',
                        size=(13, 4))
    speeds = np.linspace(0.1, 1.5, 29)
    for decay in (0.5, 1.0, 3.0, 10.0):
        x_max, stick = [], []
        for v0 in speeds:
            q = base.replace(decay=decay, base_velocity=float(v0))
            tr = simulate(q, 80.0, method='event', sample_dt=0.005)
            x_max.append(tr.x[tr.t > 40.0].max())
            stick.append(_steady_stick(tr))
        axes[0, 0].plot(speeds, x_max, '.-', label=f'delta = {decay:g} s/m')
        axes[0, 1].plot(speeds, stick, '.-', label=f'delta = {decay:g} s/m')
    coulomb = [closed_form.steady_stick_duration(base.replace(friction_law='coulomb',
                                                              base_velocity=float(v)))
               for v in speeds]
    axes[0, 1].plot(speeds, coulomb, 'k--', lw=1, label='Coulomb, eq. (12)')
    for ax, label in ((axes[0, 0], 'x_max [m]'), (axes[0, 1], 'stick duration [s]')):
        ax.set_xlabel('v0 [m/s]')
        ax.set_ylabel(label)
        ax.legend(fontsize='small')
    decays = np.array([0.5, 1.0, 2.0, 4.0, 8.0])
    window = 60.0
    x0 = 1.5
    crit = [critical_base_velocity_numeric(base.replace(decay=float(d)), x0=x0, xdot0=0.0,
                                           window=window, rtol=1e-4) for d in decays]
    coulomb_crit = closed_form.critical_base_velocity(base, x0, 0.0)
    axes[0, 2].plot(decays, crit, 'o-', label=f'negative slope (no stick within {window:g} s)')
    axes[0, 2].axhline(coulomb_crit, color='k', ls='--', lw=1, label='Coulomb, eq. (14)')
    axes[0, 2].set_xscale('log')
    axes[0, 2].set_xlabel('delta [s/m]')
    axes[0, 2].set_ylabel('critical v0 [m/s]')
    axes[0, 2].set_title(f'P0 = ({x0} m, 0); the window is part of the answer (docs/model.md 5)',
                         fontsize='small')
    axes[0, 2].legend(fontsize='small')
    fig.savefig(os.path.join(out, 'fig05_06_negative_slope.png'), dpi=90)
    return {'critical_velocity_vs_decay': dict(zip(decays.tolist(), crit, strict=True)),
            'window_s': window}


def forced_fixed_base_report(p: OscillatorParams, method: str) -> dict:
    """Stops per forcing period and the response period (in forcing periods), Figs. 7-8."""
    T = 2 * math.pi / p.drive_frequency
    j, evidence = orbit_period(p, n_transitions=40, transient=200 * T, max_period=8,
                               method=method, return_evidence=True, tol=1e-5)
    t = evidence.transitions.t
    if j is None or len(t) <= j:
        return {'j': None}
    periods = (t[j] - t[0]) / T
    return {'j': j, 'response_period_forcing_periods': round(periods, 6),
            'stops_per_forcing_period': j / periods}


def fig7_8(out: str) -> dict:
    """Forced, fixed base: Coulomb vs negative slope histories and hysteresis loops."""
    T = 2 * math.pi / FIG78.drive_frequency
    fig, axes = _figure(2, 2, 'Figs. 7-8: forced, fixed base (mu_s=0.5, mu_k=0.1, eta=0.1, '
                        'u_s=1 m); negative slope delta = 1 s/m', size=(12, 7))
    report = {}
    for law, style in (('coulomb', dict(lw=0.8)), ('exponential', dict(lw=1.8))):
        p = FIG78.replace(friction_law=law)
        method = 'event'
        traj = simulate(p, 6 * T, method=method, sample_dt=0.05)
        late = traj.t > 2 * T
        axes[0, 0].plot(traj.t[late], traj.x[late], label=law, **style)
        axes[0, 1].plot(traj.t[late], traj.v[late], label=law, **style)
        steady = type(traj)(traj.t[late], traj.x[late], traj.v[late], traj.friction[late],
                            traj.stick[late], [e for e in traj.events if e.t > 2 * T], p)
        ax = axes[1, 0] if law == 'coulomb' else axes[1, 1]
        plot_hysteresis(ax, steady, **style)
        ax.set_title(law, fontsize='small')
        report[law] = forced_fixed_base_report(p, method)
        window = cycle_window(steady)
        report[law]['dissipated_energy_per_forcing_period_J'] = (
            dissipated_energy(steady, window) if window else None)
    for ax, label in ((axes[0, 0], 'x [m]'), (axes[0, 1], "x' [m/s]")):
        ax.set_xlabel('t [s]')
        ax.set_ylabel(label)
        ax.legend(fontsize='small')
    fig.savefig(os.path.join(out, 'fig07_08_forced_fixed_base.png'), dpi=90)
    return report


def fig9(out: str) -> dict:
    """Critical base velocity vs eta: Coulomb eq. (30), negative slope numeric (window)."""
    p = OscillatorParams(mu_static=1.0, mu_kinetic=0.8, drive_amplitude=1.0)
    fig, axes = _figure(1, 1, 'Fig. 9: critical base velocity vs eta (mu_s=1, mu_k=0.8, '
                        'delta=1 s/m, u_s=1 m), initial condition eq. (26)', size=(7, 4.5))
    ax = axes[0, 0]
    fine = np.concatenate((np.linspace(0.05, 0.97, 200), np.linspace(1.03, 3.0, 200)))
    ax.plot(fine, [closed_form.forced_critical_base_velocity(p.replace(drive_frequency=float(e)))
                   for e in fine], 'k-', lw=1, label='Coulomb, eq. (30)')
    etas = np.array([0.2, 0.4, 0.6, 0.8, 1.2, 1.5, 2.0, 2.5, 3.0])
    window = 60.0
    coulomb_numeric, slope = [], []
    for eta in etas:
        q = p.replace(drive_frequency=float(eta))
        x0, xdot0 = closed_form.forced_initial_condition(q)
        coulomb_numeric.append(critical_base_velocity_numeric(q, x0, xdot0, window=window,
                                                              rtol=1e-5))
        e = q.replace(friction_law='exponential', decay=1.0)
        slope.append(critical_base_velocity_numeric(e, x0, xdot0, window=window, rtol=1e-4))
    ax.plot(etas, coulomb_numeric, 'o', ms=4, label='Coulomb, bisection on the response')
    ax.plot(etas, slope, 's--', ms=4, label=f'negative slope, no stick within {window:g} s')
    ax.set_yscale('log')
    ax.set_xlabel('eta = Omega/omega')
    ax.set_ylabel('v0* [m/s]')
    ax.legend(fontsize='small')
    fig.savefig(os.path.join(out, 'fig09_critical_velocity.png'), dpi=90)
    return {'window_s': window}


def fig10(out: str, points: int, transient: float) -> dict:
    """Bifurcation diagram of the breakaway displacement vs eta (Fig. 10)."""
    etas = np.linspace(1.0, 1.6, points)
    bd = bifurcation_diagram(FIG10, 'eta', etas, n_transitions=100, transient=transient,
                             progress=sys.stderr.isatty(), kernel=KERNEL)
    bd.save(os.path.join(out, 'fig10_bifurcation.npz'))
    fig, axes = _figure(1, 1, 'Fig. 10: breakaway displacement vs eta (v0=0.5 m/s, mu_s=1, '
                        f'mu_k=0.8, delta=1 s/m, u_s=0.5 m), {transient:g} s transient',
                        size=(10, 5))
    ax = axes[0, 0]
    for eta, xs in zip(bd.values, bd.x, strict=True):
        ax.plot(np.full(len(xs), eta), xs, ',k')
    ax.set_xlabel('eta')
    ax.set_ylabel('x at stick -> slip [m]')
    fig.savefig(os.path.join(out, 'fig10_bifurcation.png'), dpi=110)
    windows: dict[str, list] = {}
    for eta, j in zip(bd.values, bd.j, strict=True):
        windows.setdefault(str(j), []).append(round(float(eta), 4))
    return {'periods_by_j': windows}


def fig11(out: str, transient: float) -> dict:
    """Phase portraits and 3-D trajectories at the paper's eta values, with the j found."""
    from matplotlib.figure import Figure
    fig = Figure(figsize=(16, 6.5), layout='constrained')
    fig.suptitle(f"Fig. 11: responses at the paper's eta (j = transitions per period found "
                 f'here; None = no period <= 16)\n{ASSUMED}', fontsize='small')
    found = {}
    for i, eta in enumerate(FIG11_ETAS):
        p = FIG10.replace(drive_frequency=eta)
        j = orbit_period(p, n_transitions=100, transient=transient, kernel=KERNEL)
        found[str(eta)] = j
        T = 2 * math.pi / p.drive_frequency
        traj = simulate(p, transient + 12 * T, sample_dt=0.02)
        late = traj.t > transient
        steady = type(traj)(traj.t[late], traj.x[late], traj.v[late], traj.friction[late],
                            traj.stick[late], [e for e in traj.events if e.t > transient], p)
        ax = fig.add_subplot(2, len(FIG11_ETAS), i + 1)
        plot_phase_portrait(ax, steady)
        legend = ax.get_legend()
        if legend is not None:
            legend.remove()
        ax.set_title(f'eta = {eta}: j = {j}', fontsize='small')
        plot_phase_3d(fig.add_subplot(2, len(FIG11_ETAS), len(FIG11_ETAS) + i + 1,
                                      projection='3d'), steady)
    fig.savefig(os.path.join(out, 'fig11_responses.png'), dpi=80)
    return {'j_at_paper_eta': found}


def lugre_experiments(out: str) -> dict:
    """The LuGre paper's experiments with its Table I parameters (analysis/lugre.py)."""
    from matplotlib.figure import Figure

    from .analysis import lugre
    fig = Figure(figsize=(15, 8.5), layout='constrained')
    fig.suptitle('LuGre friction (Canudas de Wit et al. 1995), Table I: sigma_0 = 1e5 N/m, '
                 'sigma_1 = sqrt(1e5) N s/m, sigma_2 = 0.4 N s/m, F_C = 1 N, F_S = 1.5 N, '
                 'v_s = 1 mm/s, m = 1 kg', fontsize='small')
    axes = fig.subplots(2, 3)
    pre = lugre.presliding()
    ax = axes[0, 0]
    ax.plot(pre.x * 1e6, pre.force, 'k-', lw=1.2, label='simulated (up and back)')
    rising = pre.force[:int(np.argmax(pre.force)) + 1]
    ax.plot(pre.quasi_static(rising) * 1e6, rising, 'r--', lw=1,
            label='-(F_S/sigma_0) ln(1 - F/F_S)')
    ax.plot(rising / 1e5 * 1e6, rising, 'b:', lw=1, label='F / sigma_0')
    ax.set(xlabel='displacement x [um]', ylabel='applied force [N]',
           title='presliding: ramp to 0.95 F_S and back')
    ax.legend(fontsize='x-small')
    lag = lugre.frictional_lag()
    ax = axes[0, 1]
    for omega, v, f in zip(lag.omegas, lag.velocity, lag.friction, strict=True):
        ax.plot(v * 1e3, f, lw=1, label=f'omega = {omega:g} rad/s')
    vs = np.linspace(0.5e-3, 2.5e-3, 100)
    steady = [lugre.TABLE_I.stiffness * make_law(lugre.TABLE_I).slip_magnitude(v) for v in vs]
    ax.plot(vs * 1e3, steady, 'k--', lw=0.8, label='steady state (Stribeck)')
    ax.set(xlabel='velocity [mm/s]', ylabel='friction [N]',
           title='frictional lag: v = 1e-3 (cos(omega t) + 1.5)')
    ax.legend(fontsize='x-small')
    rates = np.array([1.0, 2.0, 5.0, 10.0, 20.0, 35.0, 50.0])
    breakaway = [lugre.breakaway_force(float(r)) for r in rates]
    ax = axes[0, 2]
    ax.plot(rates, breakaway, 'ko-', ms=4)
    ax.set(xlabel='force rate [N/s]', ylabel='break-away force [N]',
           title='break-away (|v| > v_s) against the force rate')
    slip = lugre.stick_slip(duration=40.0)
    ax = axes[1, 0]
    ax.plot(slip.t, slip.friction, 'k-', lw=0.8, label='friction [N]')
    ax.plot(slip.t, 2.0 * slip.x, 'r-', lw=0.8, label='spring force [N]')
    ax.set(xlabel='t [s]', title='stick-slip: k = 2 N/m pulled at 0.1 m/s')
    ax.legend(fontsize='x-small')
    ax = axes[1, 1]
    ax.plot(slip.t, 0.1 * slip.t - slip.x, 'k-', lw=0.8, label='mass position [m]')
    ax.plot(slip.t, 0.1 * slip.t, 'b:', lw=0.8, label='spring end [m]')
    ax.set(xlabel='t [s]', title='stick-slip: positions')
    ax.legend(fontsize='x-small')
    hunt = lugre.pid_hunting(duration=80.0)
    ax = axes[1, 2]
    ax.plot(hunt.t, hunt.x, 'k-', lw=0.8, label='x [m]')
    ax.axhline(hunt.setpoint, color='b', ls=':', lw=0.8, label='setpoint')
    ax.set(xlabel='t [s]', title='PID hunting: Kv = 6, Kp = 3, Ki = 4 (1 kHz)')
    ax.legend(fontsize='x-small')
    fig.savefig(os.path.join(out, 'lugre_experiments.png'), dpi=80)
    peak = int(np.argmax(pre.force))
    starts = [e for e in slip.events if e.kind == 'slip' and 2.0 * e.x > 1.0]
    late = hunt.t > 40.0
    return {'presliding_peak_um': round(float(pre.x[peak]) * 1e6, 4),
            'presliding_quasi_static_um': round(float(pre.quasi_static(pre.force[peak])) * 1e6,
                                                4),
            'presliding_residual_um': round(float(pre.x[-1]) * 1e6, 4),
            'lag_loop_widths_N': [round(float(w), 4) for w in lag.loop_widths()],
            'breakaway_N_by_rate': {f'{r:g}': round(f, 4)
                                    for r, f in zip(rates, breakaway, strict=True)},
            'stick_slip_breakaway_spring_force_N': round(2.0 * starts[-1].x, 4),
            'stick_slip_period_s': round(starts[-1].t - starts[-2].t, 4),
            'hunting_error_amplitude_m': round(float(np.abs(hunt.setpoint - hunt.x[late]).max()),
                                               4)}


def main(argv: Optional[list[str]] = None) -> int:
    """Entry point: writes PNGs (and a JSON report of the figures' numbers) to --out."""
    parser = argparse.ArgumentParser(prog='friction_osc_figures', description=__doc__)
    parser.add_argument('--out', default='figures', help='output folder')
    parser.add_argument('--only', help='comma-separated subset of 3,5,7,9,10,11,lugre')
    parser.add_argument('--eta-points', type=int, default=501, help='Fig. 10 sweep points')
    parser.add_argument('--transient', type=float, default=8000.0,
                        help='Figs. 10-11 transient before recording transitions [s]')
    args = parser.parse_args(argv)
    import matplotlib
    matplotlib.use('Agg')
    os.makedirs(args.out, exist_ok=True)
    jobs = {'3': lambda: fig3_4(args.out), '5': lambda: fig5_6(args.out),
            '7': lambda: fig7_8(args.out), '9': lambda: fig9(args.out),
            '10': lambda: fig10(args.out, args.eta_points, args.transient),
            '11': lambda: fig11(args.out, args.transient),
            'lugre': lambda: lugre_experiments(args.out)}
    wanted = args.only.split(',') if args.only else list(jobs)
    report = {}
    for key in wanted:
        if key not in jobs:
            print(f'friction_osc_figures: unknown figure {key!r}', file=sys.stderr)
            return ExitCode.BAD_INPUT
        start = time.perf_counter()
        report[f'fig{key}'] = jobs[key]()
        print(f'fig {key}: {time.perf_counter() - start:.1f} s', file=sys.stderr)
    path = os.path.join(args.out, 'report.json')
    if os.path.exists(path):  # --only: keep the other figures' numbers
        with open(path) as f:
            report = {**json.load(f), **report}
    with open(path, 'w') as f:
        json.dump(report, f, indent=1, default=str)
    print(json.dumps(report, indent=1, default=str))
    return ExitCode.PASSED


if __name__ == '__main__':
    sys.exit(main())
