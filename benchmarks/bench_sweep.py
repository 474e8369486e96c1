"""Fig. 10 sweep: >= 500 eta values in [1.0, 1.6], 1500 forcing periods of transient and 100
transitions each, on this machine's cores; beside a plain solve_ivp run of one value."""
import math
import os
import time

from common import row
import numpy as np

from friction_osc_ros.analysis import bifurcation_diagram, transition_map
from friction_osc_ros.dynamics.kernel import available
from friction_osc_ros.dynamics.reference import simulate_solve_ivp
from friction_osc_ros.presets import FIG10

POINTS = int(os.environ.get('BENCH_SWEEP_POINTS', '500'))
PERIODS = 1500


def main() -> None:
    etas = np.linspace(1.0, 1.6, POINTS)
    transient = PERIODS * 2 * math.pi / 1.0  # 1500 forcing periods at eta = 1 (the longest)
    kernel = 'numba' if available() else 'python'
    bifurcation_diagram(FIG10, 'eta', etas[:2], n_transitions=40, transient=10.0,
                        progress=False, kernel=kernel)  # compile (cached) outside the timing
    start = time.perf_counter()
    bd = bifurcation_diagram(FIG10, 'eta', etas, n_transitions=100, transient=transient,
                             progress=False, kernel=kernel)
    wall = time.perf_counter() - start
    row('sweep', f'Fig. 10 sweep, {POINTS} values, {os.cpu_count()} cores, {kernel} [s]',
        f'{wall:.1f}', '<= 60 s')
    one = etas[len(etas) // 2]
    start = time.perf_counter()
    transition_map(FIG10.replace(drive_frequency=float(one)), n_transitions=100,
                   transient=transient)
    python_one = time.perf_counter() - start
    row('sweep', 'one value, pure-Python engine (same model) [s]', f'{python_one:.2f}')
    row('sweep', 'per value (wall x cores / values) [s]',
        f'{wall * (os.cpu_count() or 1) / POINTS:.2f}')
    js = [j for j in bd.j]
    row('sweep', 'values with j = 1 / 2 / other / None',
        f'{js.count(1)}/{js.count(2)}/{sum(1 for j in js if j not in (1, 2, None))}/'
        f'{js.count(None)}')
    p = FIG10.replace(drive_frequency=1.3)
    duration = transient + 100 * 2 * math.pi / 1.3
    start = time.perf_counter()
    simulate_solve_ivp(p, duration, band=True, method='RK45', rtol=1e-10, atol=1e-12)
    baseline = time.perf_counter() - start
    row('sweep', 'plain solve_ivp RK45 switch model, one value [s]', f'{baseline:.1f}')
    row('sweep', 'projected solve_ivp sweep on the same cores [s]',
        f'{baseline * POINTS / (os.cpu_count() or 1):.0f}')


if __name__ == '__main__':
    main()
