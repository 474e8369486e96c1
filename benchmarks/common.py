"""Shared benchmark helpers: timing and the figures table."""
import time

ROWS: list[tuple[str, str, str, str]] = []


def row(benchmark: str, metric: str, value: str, target: str = '') -> None:
    """Record one figure (printed as a table by run_all.py)."""
    ROWS.append((benchmark, metric, value, target))
    print(f'  {benchmark:<10} {metric:<52} {value:>18}  {target}', flush=True)


def best_of(fn, repeat: int = 3) -> float:
    """Smallest wall time of `repeat` runs of fn() [s]."""
    best = float('inf')
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best
