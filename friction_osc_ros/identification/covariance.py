"""The fit's standard errors and correlations: a sandwich estimator that believes the residuals.

The textbook covariance of a least-squares fit, s^2 (J^T J)^-1, holds when the residuals are
white. A rig's are not: a model error (an unmodelled lag, a friction law that is not quite the
rig's, a held input that was not held) leaves runs of residuals of one sign, and a covariance
that ignores them is many times too small (a fit then "knows" mu_s to 1e-5 while it is 1e-3
off). Here the covariance is the heteroskedasticity and autocorrelation consistent (HAC)
sandwich of Newey and West (1987),

    cov = H^-1 Omega H^-1,   H = J^T J,
    Omega = Gamma_0 + sum_{l=1..L} (1 - l / (L + 1)) (Gamma_l + Gamma_l^T),
    Gamma_l = sum_t g_t g_{t-l}^T,   g_t = sum of J_i^T r_i over the residuals i of sample t,

with the bandwidth L of Andrews (1991) (AR(1) plug-in for the Bartlett kernel), so correlated
residuals widen the intervals by as much as they correlate, and white ones give the textbook
figure back. The physical parameters follow by the delta method. What the residuals look like
is reported: a warning when they are far from white.
"""
import math
from typing import Any

import numpy as np
from scipy import sparse

from ..dynamics import OscillatorParams
from .problem import ShootingProblem

#: A correlation beyond this, a condition number beyond `ILL_CONDITIONED`: warnings.
HIGH_CORRELATION = 0.99
ILL_CONDITIONED = 1e10
#: Lag-1 autocorrelation of the position residuals above this: far from white (the model's
#: error is then as large as the sensor's noise).
NOT_WHITE = 0.5


def parameter_covariance(problem: ShootingProblem, result: Any, free: tuple[str, ...]
                         ) -> tuple[dict[str, float], np.ndarray, list[str]]:
    """Standard errors and correlations of the physical free parameters, and warnings.

    `result` is scipy's least-squares result at the optimum (its `jac`, `fun` and `x`).
    """
    notes: list[str] = []
    k = problem.n_global
    J = result.jac.toarray() if sparse.issparse(result.jac) else np.asarray(result.jac)
    residuals = np.asarray(result.fun, dtype=float)
    sandwich = _Sandwich(J, residuals, problem.row_samples(), k)
    z = np.asarray(result.x, dtype=float)
    zero = [free[i] for i in sandwich.zero]
    notes += [f'{name}: the data do not depend on it at all (zero Jacobian column): it cannot '
              'be identified from this record' for name in zero]
    if sandwich.condition > ILL_CONDITIONED and not zero:
        involved = [free[i] for i in sandwich.weakest()]
        notes.append(f'the Jacobian is ill-conditioned (condition number '
                     f'{sandwich.condition:.3g}): the data cannot pin '
                     f'{" and ".join(involved) or "the segment states"} separately')
    jacobian = _physical_jacobian(problem, z[:k], free)
    covariance = jacobian @ sandwich.covariance[:k, :k] @ jacobian.T
    variances = np.clip(np.diag(covariance), 0.0, None)
    errors = {name: math.inf if name in zero else float(math.sqrt(variances[i]))
              for i, name in enumerate(free)}
    sd = np.sqrt(variances)
    with np.errstate(invalid='ignore', divide='ignore'):
        correlation = covariance / np.outer(sd, sd)
    notes += [f'{free[i]} and {free[j]} are correlated at {correlation[i, j]:.4f}: the data pin '
              'a combination of them'
              for i in range(k) for j in range(i + 1, k)
              if abs(correlation[i, j]) > HIGH_CORRELATION]
    white = np.clip(np.diag(jacobian @ sandwich.white[:k, :k] @ jacobian.T), 0.0, None)
    notes += _whiteness_notes(problem, residuals, variances, white, free, zero)
    return errors, correlation, notes


class _Sandwich:
    """The HAC sandwich of a Jacobian and its residuals (columns scaled to unit norm)."""

    def __init__(self, J: np.ndarray, residuals: np.ndarray, samples: np.ndarray, k: int):
        scale = np.linalg.norm(J, axis=0)
        self.zero = [i for i in range(k) if scale[i] == 0.0]
        scale = np.where(scale > 0, scale, 1.0)
        Js = J / scale
        _, sv, self._vt = np.linalg.svd(Js, full_matrices=False)
        self._k = k
        self.condition = sv[0] / sv[-1] if sv[-1] > 0 else math.inf
        inverse = (self._vt.T / np.where(sv > sv[0] * 1e-14, sv ** 2, np.inf)) @ self._vt
        scores = sample_scores(Js, residuals, samples)
        middle = newey_west(scores, andrews_bandwidth(scores[:, :k]))
        unscale = 1.0 / np.outer(scale, scale)
        self.covariance = inverse @ middle @ inverse * unscale
        dof = max(len(residuals) - len(scale), 1)
        self.white = float(residuals @ residuals) / dof * inverse * unscale

    def weakest(self) -> list[int]:
        """The (up to two) global unknowns of the Jacobian's weakest direction."""
        weakest = self._vt[-1, :self._k]
        return [int(i) for i in np.argsort(-np.abs(weakest))[:2] if abs(weakest[i]) > 0.3]


def sample_scores(J: np.ndarray, residuals: np.ndarray, samples: np.ndarray) -> np.ndarray:
    """g_t: the rows' scores J_i r_i summed over the residuals of each sample (in time order)."""
    order = np.unique(samples, return_inverse=True)[1]
    scores = np.zeros((int(order.max()) + 1 if len(order) else 0, J.shape[1]))
    np.add.at(scores, order, J * residuals[:, None])
    return scores


def andrews_bandwidth(scores: np.ndarray) -> int:
    """The Bartlett-kernel bandwidth of Andrews (1991), AR(1) plug-in over the score columns."""
    n = len(scores)
    if n < 3:
        return 0
    top, bottom = 0.0, 0.0
    for column in scores.T:
        previous, current = column[:-1], column[1:]
        denominator = float(previous @ previous)
        if denominator <= 0:
            continue
        rho = min(max(float(previous @ current) / denominator, -0.97), 0.97)
        variance = float(np.mean((current - rho * previous) ** 2))
        top += 4 * rho ** 2 * variance ** 2 / ((1 - rho) ** 6 * (1 + rho) ** 2)
        bottom += variance ** 2 / (1 - rho) ** 4
    if bottom <= 0:
        return 0
    return min(int(math.ceil(1.1447 * (top / bottom * n) ** (1 / 3))), n - 1)


def newey_west(scores: np.ndarray, lags: int) -> np.ndarray:
    """Omega = Gamma_0 + sum_l (1 - l / (L + 1)) (Gamma_l + Gamma_l^T) of the scores."""
    omega = scores.T @ scores
    for lag in range(1, lags + 1):
        gamma = scores[lag:].T @ scores[:-lag]
        omega += (1 - lag / (lags + 1)) * (gamma + gamma.T)
    return omega


def _whiteness_notes(problem: ShootingProblem, residuals: np.ndarray, variances: np.ndarray,
                     white: np.ndarray, free: tuple[str, ...], zero: list[str]) -> list[str]:
    """A warning when the position residuals are far from white, with what it did to the errors."""
    rho = problem.position_autocorrelation(residuals)
    if not rho > NOT_WHITE:
        return []
    with np.errstate(invalid='ignore', divide='ignore'):
        widening = np.sqrt(variances / white)
    shown = [(free[i], widening[i]) for i in range(len(free))
             if free[i] not in zero and math.isfinite(widening[i])]
    most = max(shown, key=lambda pair: pair[1]) if shown else None
    effect = (f' (up to {most[1]:.3g}x the white-noise figure, {most[0]})' if most else '')
    return [f'the residuals are far from white (lag-1 autocorrelation of the position error '
            f'{rho:.3f}): the model misses part of the record (an unmodelled lag, another '
            f'friction law, inputs the log does not carry); the standard errors account for '
            f'the correlation{effect}, but a model error also biases the fit']


def _physical_jacobian(problem: ShootingProblem, theta: np.ndarray, free: tuple[str, ...]
                       ) -> np.ndarray:
    """d(physical parameters)/d(fitted coordinates) by central differences (delta method)."""
    k = len(theta)
    G = np.zeros((k, k))
    for j in range(k):
        h = 1e-7 * max(1.0, abs(theta[j]))
        up, down = theta.copy(), theta.copy()
        up[j] += h
        down[j] -= h
        G[:, j] = (physical(problem, up, free) - physical(problem, down, free)) / (2 * h)
    return G


def physical(problem: ShootingProblem, theta: np.ndarray, free: tuple[str, ...]) -> np.ndarray:
    """The physical values of the free names (and the delay) at fitted coordinates `theta`."""
    try:
        p: OscillatorParams
        p, delay = problem.to_params(theta)
    except ValueError:
        return np.full(len(free), np.nan)
    return np.array([delay if name == 'delay' else getattr(p, name) for name in free])
