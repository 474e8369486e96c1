"""Control metrics of a run on its step grid (pure numpy): the definitions the assessments use.

Every function takes the grid times `t` [s] and the arrays it needs, and a window; an empty
window gives NaN (an assessment then cannot pass). For a step of the reference from r0 to r1 at
ts, judged until the next step (or the end):

* overshoot = max(0, (max y - r1) / (r1 - r0)) x 100 [%] (mirrored for a downward step);
* rise time = the first time y reaches r0 + 0.9 (r1 - r0) minus the first time it reaches
  r0 + 0.1 (r1 - r0) [s] (inf if it never does);
* settling time = the time after ts from which |y - r1| stays within the tolerance to the end of
  the window, minus ts [s] (inf if it never settles).

For a planned move of the reference (a ramp, or trajectory rows that change) from r0 at ta to
r1 at te: the following error is max |r - y| over ta <= t <= te; settling after the move is the
settling time of the step to r1 at te (judged until the reference's next change).

One window rule for every metric and assessment: a window from `after` to `before` holds the
samples with after <= t <= before (`window`), to within WINDOW_EPS, so that the grids of an
in-process run (t = k h) and of its log (t = stamp x 1e-9) give the same samples.
"""
from dataclasses import dataclass
import math

import numpy as np


@dataclass(frozen=True)
class Step:
    """A step of the reference: from `r0` to `r1` at `at` [s], judged until `until` [s]."""

    at: float
    r0: float
    r1: float
    until: float


@dataclass(frozen=True)
class Move:
    """A planned move of the reference: from `r0` at `at` to `r1` at `end` [s].

    A ramp, or rows of a trajectory that change; judged until `until` [s] (the reference's
    next change).
    """

    at: float
    end: float
    r0: float
    r1: float
    until: float

    def arrival(self) -> Step:
        """The move's end as a step to `r1` (what settling after the move is judged on)."""
        return Step(self.end, self.r0, self.r1, self.until)


#: How far a sample may stand outside a window's ends and be in it [s] (far below a step, the
#: shortest of which is 1 us; far above the rounding of t on any path).
WINDOW_EPS = 1e-9


def window(t: np.ndarray, start: float, end: float = math.inf) -> np.ndarray:
    """The samples of the window start <= t <= end (to within WINDOW_EPS)."""
    return (t >= start - WINDOW_EPS) & (t <= end + WINDOW_EPS)


def overshoot(t: np.ndarray, y: np.ndarray, step: Step) -> float:
    """Overshoot of `y` past the step's final value, in percent of the step.

    NaN where `y` never reached 90 % of the step: no response is no good response.
    """
    m = window(t, step.at, step.until)
    if not m.any() or step.r1 == step.r0 or not math.isfinite(rise_time(t, y, step)):
        return math.nan
    if step.r1 > step.r0:
        return max(0.0, (float(np.max(y[m])) - step.r1) / (step.r1 - step.r0)) * 100.0
    return max(0.0, (step.r1 - float(np.min(y[m]))) / (step.r0 - step.r1)) * 100.0


def rise_time(t: np.ndarray, y: np.ndarray, step: Step) -> float:
    """10-90 % rise time of `y` after the step [s]; inf if it does not rise that far."""
    m = window(t, step.at, step.until)
    if not m.any() or step.r1 == step.r0:
        return math.nan
    tt, yy = t[m], y[m]
    sign = 1.0 if step.r1 > step.r0 else -1.0
    progress = sign * (yy - step.r0) / abs(step.r1 - step.r0)
    low, high = np.flatnonzero(progress >= 0.1), np.flatnonzero(progress >= 0.9)
    if not len(low) or not len(high):
        return math.inf
    return float(tt[high[0]] - tt[low[0]])


def settling_time(t: np.ndarray, y: np.ndarray, step: Step, tolerance: float) -> float:
    """Time after the step from which |y - r1| <= tolerance to the window's end [s].

    inf if y is outside the band at the window's end.
    """
    m = window(t, step.at, step.until)
    if not m.any():
        return math.nan
    tt, outside = t[m], np.abs(y[m] - step.r1) > tolerance
    if outside[-1]:
        return math.inf
    last_out = np.flatnonzero(outside)
    start = tt[0] if not len(last_out) else tt[last_out[-1] + 1]
    return float(start - step.at)


def following_error(t: np.ndarray, y: np.ndarray, r: np.ndarray, move: Move) -> float:
    """max |r - y| while the reference moves, at <= t <= end (NaN: no sample in it)."""
    m = window(t, move.at, move.end) & np.isfinite(y)
    return float(np.max(np.abs(r[m] - y[m]))) if m.any() else math.nan


def mean_abs(t: np.ndarray, e: np.ndarray, after: float) -> float:
    """Mean |e| over t >= after (the grid is uniform: the time average)."""
    m = window(t, after) & np.isfinite(e)
    return float(np.mean(np.abs(e[m]))) if m.any() else math.nan


def rms(t: np.ndarray, e: np.ndarray, after: float) -> float:
    """Root mean square of e over t >= after."""
    m = window(t, after) & np.isfinite(e)
    return float(np.sqrt(np.mean(e[m] ** 2))) if m.any() else math.nan


def max_abs(t: np.ndarray, e: np.ndarray, after: float) -> float:
    """Largest |e| over t >= after."""
    m = window(t, after) & np.isfinite(e)
    return float(np.max(np.abs(e[m]))) if m.any() else math.nan


def integral(t: np.ndarray, f: np.ndarray, after: float) -> float:
    """Trapezoidal integral of f over t >= after."""
    m = window(t, after) & np.isfinite(f)
    return float(np.trapezoid(f[m], t[m])) if m.sum() >= 2 else math.nan


def iae(t: np.ndarray, e: np.ndarray, after: float) -> float:
    """Integral of |e| dt over t >= after."""
    return integral(t, np.abs(e), after)


def ise(t: np.ndarray, e: np.ndarray, after: float) -> float:
    """Integral of e^2 dt over t >= after."""
    return integral(t, e ** 2, after)


def itae(t: np.ndarray, e: np.ndarray, after: float) -> float:
    """Integral of (t - after) |e| dt over t >= after."""
    return integral(t, (t - after) * np.abs(e), after)


def energy(t: np.ndarray, u: np.ndarray, after: float) -> float:
    """Control energy, the integral of u^2 dt over t >= after [N^2 s]."""
    return integral(t, u ** 2, after)


def total_variation(t: np.ndarray, u: np.ndarray, after: float) -> float:
    """Sum of |u[k+1] - u[k]| over t >= after [N]."""
    m = window(t, after) & np.isfinite(u)
    return float(np.sum(np.abs(np.diff(u[m])))) if m.sum() >= 2 else math.nan


def stick_count(t: np.ndarray, stick: np.ndarray, after: float, before: float) -> float:
    """Number of stick phases that begin (slip -> stick) in (after, before].

    In the window [after, before]: a stick flag set that was not at the sample before.
    """
    m = window(t, after, before)
    s = stick[m]
    return float(np.count_nonzero(s[1:] & ~s[:-1])) if m.sum() >= 2 else math.nan


def stick_time(t: np.ndarray, stick: np.ndarray, after: float, before: float,
               step: float) -> float:
    """Time spent stuck in [after, before] [s] (steps stuck x step size)."""
    m = window(t, after, before)
    return float(np.count_nonzero(stick[m]) * step) if m.any() else math.nan
