"""Identification of a 60 s, 1 kHz log (Coulomb): the fit time, and the rollout behind it.

The log is the plant with known parameters, 1 mm / 1 cm/s sensor noise and a 12 ms input delay
(friction_osc_ros/testing/rigs.py). The peer of the compiled rollout (`kernel.rollout`) is the
same rollout through the engine's `advance_to`, point by point, timed the same way (medians). Then
how often the fit's 95 % intervals cover the truth over 20 rigs (testing/fit_coverage.py).
"""
import os
import tempfile
import time

from common import median_time, row

from friction_osc_ros.dynamics import make_engine, OscillatorParams
from friction_osc_ros.identification import identify, read_recording
from friction_osc_ros.identification.problem import ShootingProblem
from friction_osc_ros.testing.fit_coverage import coverage
from friction_osc_ros.testing.rigs import excitation, simulate_rig, write_bag

RIG = OscillatorParams(mass=1.2, stiffness=2.5, normal_force=1.0, mu_static=0.9, mu_kinetic=0.6,
                       base_velocity=0.3)
DURATION, DELAY = 60.0, 0.012


def main() -> None:
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, 'rig.mcap')
        forces, belts = excitation(DURATION, 1)
        t, x, v = simulate_rig(RIG, DURATION, DELAY, forces, belts)
        write_bag(path, t, x, v, forces, belts, noise=(1e-3, 1e-2), seed=1)
        start = time.perf_counter()
        recording = read_recording(path)
        read = time.perf_counter() - start
        start = time.perf_counter()
        fit = identify(recording, law='coulomb')
        total = time.perf_counter() - start
    row('identify', f'read a {DURATION:g} s, 1 kHz bag (mcap-ros2 decoding) [s]', f'{read:.2f}')
    row('identify', f'fit, Coulomb, {DURATION:g} s at 1 kHz [s]', f'{total:.1f}', '<= 60')
    row('identify', 'function evaluations (without the Jacobians)', f'{fit.iterations}')
    errors = {n: abs(getattr(fit.params, n) / getattr(RIG, n) - 1)
              for n in ('mu_static', 'mu_kinetic', 'mass', 'stiffness')}
    row('identify', 'largest relative error of mu_s, mu_k, m, k',
        f'{max(errors.values()):.2e}', '<= 2e-2')
    row('identify', 'delay found / true [ms]', f'{fit.delay * 1e3:.2f} / {DELAY * 1e3:g}')
    problem = ShootingProblem(recording, fit.params, (), False, fit.delay, 0.05, [0],
                               len(recording.t) - 1, 1e-3, 1e-2, 'switch')
    n = len(recording.t) - 1
    compiled = median_time(lambda: problem.rollout(fit.params, fit.delay, 0, n, 0.0, 0.0), 3)
    point_by_point = median_time(lambda: _point_by_point(fit.params, recording, fit.delay), 3)
    problem.method = 'event'  # one advance_to per input change, samples on the grid
    event = median_time(lambda: problem.rollout(fit.params, fit.delay, 0, n, 0.0, 0.0), 3)
    row('identify', f'one {DURATION:g} s rollout: kernel.rollout [s]', f'{compiled:.3f}')
    row('identify', 'the same, CompiledSwitchEngine.advance_to point by point [s]',
        f'{point_by_point:.3f}', f'{point_by_point / compiled:.0f}x')
    row('identify', 'the same, event engine, one advance_to per input change [s]',
        f'{event:.3f}', f'{event / compiled:.1f}x')
    lugre()
    honest_intervals()


def honest_intervals() -> None:
    """How often the 95 % intervals cover the truth over 20 rigs (own excitation and noise)."""
    truth = OscillatorParams(mass=1.0, stiffness=2.0, normal_force=1.0, mu_static=1.15,
                             mu_kinetic=0.8, base_velocity=0.4)
    start = time.perf_counter()
    counts, _ = coverage(truth, range(1, 21), 60.0, 0.005, (1e-4, 1e-3))
    seconds = time.perf_counter() - start
    row('identify', '95 % intervals covering the truth of 20 rigs (mu_s, mu_k, m, k)',
        ' '.join(str(counts[n]) for n in ('mu_static', 'mu_kinetic', 'mass', 'stiffness')),
        '17-20 each')
    row('identify', '20 fits of 60 s rigs on 2 workers [s]', f'{seconds:.0f}')


def lugre() -> None:
    """A 20 s LuGre log (bristles held): the fit, and its rollout compiled vs the engine."""
    truth = RIG.replace(friction_law='lugre', stribeck_velocity=0.2, viscous_damping=0.3,
                        bristle_stiffness=1e4, bristle_damping=0.5)
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, 'lugre.mcap')
        forces, belts = excitation(20.0, 1, force=0.3)
        t, x, v = simulate_rig(truth, 20.0, DELAY, forces, belts)
        write_bag(path, t, x, v, forces, belts, noise=(1e-3, 1e-2), seed=1)
        recording = read_recording(path)
    start = time.perf_counter()
    fit = identify(recording, law='lugre', fix={'bristle_stiffness': 1e4, 'bristle_damping': 0.5})
    total = time.perf_counter() - start
    errors = [abs(getattr(fit.params, n) / getattr(truth, n) - 1)
              for n in ('mu_static', 'mu_kinetic', 'mass', 'stiffness', 'stribeck_velocity',
                        'viscous_damping')]
    row('identify', 'fit, LuGre, 20 s at 1 kHz (Stribeck pre-fit included) [s]', f'{total:.1f}')
    row('identify', 'LuGre: largest relative error (mu_s, mu_k, m, k, v_s, sigma_2)',
        f'{max(errors):.2e}', '<= 3e-2')
    problem = ShootingProblem(recording, fit.params, (), False, fit.delay, 0.05, [0],
                               len(recording.t) - 1, 1e-3, 1e-2, 'switch')
    n = len(recording.t) - 1
    compiled = median_time(lambda: problem.rollout(fit.params, fit.delay, 0, n, 0.0, 0.0), 3)
    engine_loop = median_time(lambda: _point_by_point(fit.params, recording, fit.delay), 1)
    row('identify', 'one 20 s LuGre rollout: lugre_kernel.rollout / LuGreEngine per sample [s]',
        f'{compiled:.3f} / {engine_loop:.2f}', f'{engine_loop / compiled:.0f}x')


def _point_by_point(params, recording, delay) -> None:
    """The rollout as a per-sample loop of the compiled engine (the peer of kernel.rollout)."""
    engine = make_engine(params)
    for target, force, belt in zip(recording.t[1:].tolist(),
                                   recording.force.delayed(recording.t[:-1], delay).tolist(),
                                   recording.base_velocity.delayed(recording.t[:-1],
                                                                   delay).tolist(),
                                   strict=True):
        engine.advance_to(target, base_velocity=belt, external_force=force)

if __name__ == '__main__':
    main()
