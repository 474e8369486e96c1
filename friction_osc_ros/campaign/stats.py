"""Statistics of a campaign's verdicts: the pass rate's interval, sensitivities, the boundary.

- Pass rate: the Wilson score interval (scipy's `binomtest(...).proportion_ci`).
- Sensitivity of a verdict to a varied key: Spearman's rank correlation between the key's
  values and the verdict (1 pass, 0 fail); +1: passes grow with the key, 0: no monotone effect.
- The estimated pass/fail boundary over two keys: the 0.5 contour of a logistic regression of
  the verdict on the two keys, standardised, with their squares and product (a conic boundary),
  L2-regularised (`PENALTY`) so that perfectly separated verdicts still give a finite fit.
"""
from typing import Callable, Optional, Sequence

import numpy as np
from scipy import optimize, stats

from ..dynamics import ExitCode

#: The L2 penalty of the boundary's logistic fit (per coefficient, on standardised keys).
PENALTY = 1e-2


def wilson_interval(passed: int, runs: int, confidence: float = 0.95) -> tuple[float, float]:
    """The Wilson score interval of a pass rate (nan, nan without runs)."""
    if runs == 0:
        return float('nan'), float('nan')
    ci = stats.binomtest(passed, runs).proportion_ci(confidence_level=confidence,
                                                      method='wilson')
    return float(ci.low), float(ci.high)


def requirement_met(passed: int, runs: int, pass_rate: float,
                    confidence: Optional[float] = None) -> bool:
    """The campaign's verdict: the pass rate is at least `pass_rate`.

    With `confidence`, the lower end of its Wilson interval at that level must be; never met
    without runs.
    """
    if runs == 0:
        return False
    if confidence is None:
        return passed / runs >= pass_rate
    return wilson_interval(passed, runs, confidence)[0] >= pass_rate


def sensitivity(values: np.ndarray, passed: np.ndarray) -> float:
    """Spearman's rank correlation of `passed` (0/1) with `values`; nan if either is constant."""
    values, passed = np.asarray(values, dtype=float), np.asarray(passed, dtype=float)
    keep = np.isfinite(values) & np.isfinite(passed)
    if keep.sum() < 3 or np.ptp(values[keep]) == 0 or np.ptp(passed[keep]) == 0:
        return float('nan')
    return float(stats.spearmanr(values[keep], passed[keep]).statistic)


def separating_pair(columns: dict[str, np.ndarray], passed: np.ndarray) -> Optional[tuple[str,
                                                                                         str]]:
    """The two numeric keys whose verdict sensitivities are largest in magnitude."""
    scored = sorted(((abs(s), name) for name, x in columns.items()
                     if np.isfinite(s := sensitivity(x, passed))), reverse=True)
    names = [name for _, name in scored] + [n for n in columns if n not in
                                            {name for _, name in scored}]
    return (names[0], names[1]) if len(names) >= 2 else None


def _features(u: np.ndarray, w: np.ndarray) -> np.ndarray:
    return np.column_stack([np.ones_like(u), u, w, u * u, u * w, w * w])


def logistic_boundary(x: np.ndarray, y: np.ndarray, passed: np.ndarray
                      ) -> Optional[Callable[[np.ndarray, np.ndarray], np.ndarray]]:
    """P(pass | x, y) of the regularised quadratic logistic fit; None if one verdict only."""
    x, y, target = (np.asarray(a, dtype=float) for a in (x, y, passed))
    keep = np.isfinite(x) & np.isfinite(y) & np.isfinite(target)
    x, y, target = x[keep], y[keep], target[keep]
    if len(x) < 3 or target.min() == target.max() or np.ptp(x) == 0 or np.ptp(y) == 0:
        return None
    centre, scale = (x.mean(), y.mean()), (x.std(), y.std())
    X = _features((x - centre[0]) / scale[0], (y - centre[1]) / scale[1])

    def loss(beta: np.ndarray) -> tuple[float, np.ndarray]:
        z = X @ beta
        value = np.sum(np.logaddexp(0.0, z) - target * z) + 0.5 * PENALTY * beta[1:] @ beta[1:]
        gradient = X.T @ (stats.logistic.cdf(z) - target)
        gradient[1:] += PENALTY * beta[1:]
        return float(value), gradient

    beta = optimize.minimize(loss, np.zeros(X.shape[1]), jac=True, method='L-BFGS-B').x

    def probability(xg: np.ndarray, yg: np.ndarray) -> np.ndarray:
        F = _features(((np.asarray(xg) - centre[0]) / scale[0]).ravel(),
                      ((np.asarray(yg) - centre[1]) / scale[1]).ravel())
        return stats.logistic.cdf(F @ beta).reshape(np.shape(xg))

    return probability


def worst_first(exit_codes: Sequence[int], margins: np.ndarray) -> np.ndarray:
    """Run order for the report: incomplete runs, then failures by their worst relative margin.

    `margins` (runs x assessments): each assessment's margin over the magnitude of its limit
    (negative: failed).
    """
    codes = np.asarray(exit_codes)
    worst = np.nanmin(np.where(np.isfinite(margins), margins, np.inf), axis=1) \
        if margins.size else np.zeros(len(codes))
    rank = np.where(codes == ExitCode.INCOMPLETE, 0, np.where(
        codes == ExitCode.FAILED, 1, np.where(codes == ExitCode.BAD_INPUT, 2, 3)))
    return np.lexsort((worst, rank))
