"""Shared benchmark helpers: timing, the figures table, the earlier stick field."""
import statistics
import time

from friction_osc_ros.dynamics import Mode, SwitchEngine

ROWS: list[tuple[str, str, str, str]] = []


def row(benchmark: str, metric: str, value: str, target: str = '') -> None:
    """Record one figure (printed as a table by run_all.py)."""
    ROWS.append((benchmark, metric, value, target))
    print(f'  {benchmark:<10} {metric:<52} {value:>18}  {target}', flush=True)


def median_time(fn, repeat: int = 5) -> float:
    """Median wall time of `repeat` runs of fn() [s]."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def per_call_us(fn, calls: int = 100_000) -> float:
    """Mean wall time of one call of fn() over `calls` calls [us]."""
    start = time.perf_counter()
    for _ in range(calls):
        fn()
    return (time.perf_counter() - start) / calls * 1e6


class VelocityStickField(SwitchEngine):
    """The switch engine with the stick field x1' = x2 (the package's form before eq. 19)."""

    def _vector_field(self, mode):
        if mode is Mode.STICK:
            V = self._inputs.V
            return lambda t, x, y: (y, V - y)
        return super()._vector_field(mode)
