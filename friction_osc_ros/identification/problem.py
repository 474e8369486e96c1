"""The identification's multiple-shooting problem: parameters, rollouts, residuals (eq. 1).

The parameter vector maps to OscillatorParams (log10 where a parameter spans decades); each
shooting segment is rolled out from its own initial state with the recorded inputs; the
residuals are the position and velocity errors of every segment and the continuity gaps.
"""
from dataclasses import dataclass, field
import math
from typing import Optional
import warnings as python_warnings

import numpy as np
from scipy import sparse

from ..dynamics import (
    DissipativityWarning,
    kernel,
    lugre_kernel,
    make_engine,
    OscillatorParams,
    Status,
)
from ..dynamics.laws import stribeck_curve
from ..dynamics.lugre import dissipativity_bound
from .data import Recording

#: Fitted in log10 (positive, over decades).
_LOG = ('mass', 'stiffness', 'decay', 'stribeck_velocity', 'bristle_stiffness')
_BOUNDS = {'mass': (-6.0, 6.0), 'stiffness': (-6.0, 9.0), 'decay': (-4.0, 4.0),
           'stribeck_velocity': (-7.0, 2.0), 'bristle_stiffness': (0.0, 10.0),
           'mu_kinetic': (0.0, 10.0), 'mu_static': (0.0, 10.0), 'viscous_damping': (0.0, 1e6),
           'bristle_damping': (0.0, 1.0)}
#: Relative finite-difference steps: the compiled switch rollouts are exact to ~1e-10, the
#: LuGre ones to their rtol (1e-7), so their differences need steps far above that.
DIFF_STEP, LUGRE_DIFF_STEP = 1e-6, 1e-4
#: Weight of the continuity residuals against one data residual.
CONTINUITY_WEIGHT = 10.0
@dataclass
class ShootingProblem:
    """The fit's unknowns, data and residuals (one row per segment sample)."""

    recording: Recording
    base: OscillatorParams
    names: tuple[str, ...]          # free physical names, in vector order
    fit_delay: bool
    delay: float                    # when not fitted
    max_delay: float
    starts: np.ndarray              # sample index of each segment's start
    stop: int                       # last sample index of the fitting window (inclusive)
    sigma_x: float
    sigma_v: float
    method: str
    failures: list[str] = field(default_factory=list)
    #: The last `residuals` point and its pieces (the Jacobian at the same point reuses them).
    _last: Optional[tuple[np.ndarray, Optional[tuple[list, list]]]] = field(
        default=None, repr=False, compare=False)
    _pattern: Optional[sparse.csr_matrix] = field(default=None, repr=False, compare=False)

    @property
    def n_global(self) -> int:
        """The global unknowns: the free parameters and the delay if fitted."""
        return len(self.names) + (1 if self.fit_delay else 0)

    # ------------------------------------------------------------- parameter vector
    def to_params(self, theta: np.ndarray) -> tuple[OscillatorParams, float]:
        """(parameters, delay [s]) of the global unknowns `theta`."""
        values = dict(zip(self.names, theta[:len(self.names)], strict=True))
        changes: dict[str, float] = {}
        for name, value in values.items():
            changes[name] = 10.0 ** value if name in _LOG else float(value)
        mu_k = changes.get('mu_kinetic', self.base.mu_kinetic)
        if 'mu_static' in changes:  # fitted as the gap mu_s - mu_k >= 0
            changes['mu_static'] = mu_k + changes['mu_static']
        if 'bristle_damping' in changes:  # fitted as a fraction of the dissipativity bound
            p = self.base.replace(**{k: v for k, v in changes.items()
                                     if k != 'bristle_damping'})
            changes['bristle_damping'] = changes['bristle_damping'] * _damping_scale(p)
        delay = float(theta[len(self.names)]) if self.fit_delay else self.delay
        p = self.base.replace(**changes)
        if p.law_traits.bristles and 'bristle_damping' not in changes:
            # a held sigma_1 stays within the dissipativity bound
            p = p.replace(bristle_damping=min(p.bristle_damping, dissipativity_bound(p)))
        return p, delay

    def from_params(self, p: OscillatorParams) -> np.ndarray:
        """The free parameters of `p` as the vector (log10 where it spans decades)."""
        theta = []
        for name in self.names:
            value = getattr(p, name)
            if name == 'mu_static':
                value = p.mu_static - p.mu_kinetic
            elif name == 'bristle_damping':
                bound = _damping_scale(p)
                value = min(1.0, value / bound) if bound > 0 else 0.0
            theta.append(math.log10(value) if name in _LOG else value)
        return np.array(theta, dtype=float)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) of the global unknowns."""
        low = [_BOUNDS[n][0] for n in self.names] + ([0.0] if self.fit_delay else [])
        high = [_BOUNDS[n][1] for n in self.names] + ([self.max_delay] if self.fit_delay
                                                      else [])
        return np.array(low), np.array(high)

    # ------------------------------------------------------------- rollouts
    def compiled(self, p: OscillatorParams) -> bool:
        """True if the rollouts of `p` run in the compiled kernel (`kernel.rollout`)."""
        return self.method == 'switch' and kernel.available() and p.law_traits.compiled_switch

    def rollout(self, p: OscillatorParams, delay: float, a: int, b: int, x0: float,
                v0: float) -> tuple[np.ndarray, np.ndarray]:
        """Simulated (x, x') at samples a..b from (x0, v0) at sample a."""
        rec = self.recording
        t = rec.t
        points = [t[a + 1:b + 1]]
        for series in (rec.force, rec.base_velocity):
            if series is not None:
                shifted = series.time + delay
                points.append(shifted[(shifted > t[a]) & (shifted < t[b])])
        timeline = np.unique(np.concatenate(points))
        starts = np.concatenate(([t[a]], timeline[:-1]))
        force = rec.force.delayed(starts, delay)
        belt = (rec.base_velocity.delayed(starts, delay) if rec.base_velocity is not None
                else np.full(len(starts), p.base_velocity))
        is_sample = np.isin(timeline, t[a + 1:b + 1])
        if self.compiled(p):
            status, xs, vs = kernel.rollout(p, x0, v0, t[a], timeline, belt, force, is_sample)
            return self._held_after_failure(status, xs, vs, x0, v0, a, b, t)
        if p.law_traits.bristles and lugre_kernel.available():
            status, xs, vs, _ = lugre_kernel.rollout(
                p, x0, v0, _steady_bristle(p, x0, v0, rec, delay, t[a]), t[a], timeline, belt,
                force, is_sample)
            return self._held_after_failure(status, xs, vs, x0, v0, a, b, t)
        with python_warnings.catch_warnings():
            python_warnings.simplefilter('ignore', DissipativityWarning)
            if p.law_traits.bristles:
                engine = make_engine(p, x0, v0, t0=t[a],
                                     z0=_steady_bristle(p, x0, v0, rec, delay, t[a]))
            else:
                engine = make_engine(p, x0, v0, method=self.method, t0=t[a])
        if rec.uniform:  # one call per input change, the samples on the engine's grid
            changes = np.flatnonzero((np.diff(force) != 0) | (np.diff(belt) != 0)) + 1
            ends = np.concatenate((timeline[changes - 1], [t[b]]))
            x_parts, v_parts = [np.array([x0])], [np.array([v0])]
            for k, end in enumerate(ends.tolist()):
                first = 0 if k == 0 else changes[k - 1]
                advance = engine.advance_to(end, base_velocity=float(belt[first]),
                                            external_force=float(force[first]),
                                            sample_dt=rec.period)
                if advance.status == Status.FAILED:
                    self.failures.append(advance.message)
                    break
                x_parts.append(advance.samples.x)
                v_parts.append(advance.samples.v)
            x_grid, v_grid = np.concatenate(x_parts), np.concatenate(v_parts)
            missing = b - a + 1 - len(x_grid)
            if missing > 0:  # a failure: hold the last state
                x_grid = np.concatenate((x_grid, np.full(missing, x_grid[-1])))
                v_grid = np.concatenate((v_grid, np.full(missing, v_grid[-1])))
            return x_grid[:b - a + 1], v_grid[:b - a + 1]
        x_out, v_out = [x0], [v0]
        for target, f, vb, sample in zip(timeline.tolist(), force.tolist(), belt.tolist(),
                                         is_sample.tolist(), strict=True):
            if engine.status != Status.FAILED:
                advance = engine.advance_to(target, base_velocity=vb, external_force=f,
                                            samples=False)
                if advance.status == Status.FAILED:
                    self.failures.append(advance.message)
            if sample:
                x_out.append(engine.x)
                v_out.append(engine.v)
        return np.array(x_out), np.array(v_out)

    def _held_after_failure(self, status: str, xs: np.ndarray, vs: np.ndarray, x0: float,
                            v0: float, a: int, b: int, t: np.ndarray
                            ) -> tuple[np.ndarray, np.ndarray]:
        """A compiled rollout's samples from sample a, the last state held after a failure."""
        if status != Status.FINISHED:
            self.failures.append(f'the {self.base.friction_law} model failed after '
                                 f't = {t[a + len(xs)]:g} s (step-size underflow)')
            xs = np.concatenate((xs, np.full(b - a - len(xs), xs[-1] if len(xs) else x0)))
            vs = np.concatenate((vs, np.full(b - a - len(vs), vs[-1] if len(vs) else v0)))
        return np.concatenate(([x0], xs)), np.concatenate(([v0], vs))

    def _segment(self, p: OscillatorParams, delay: float, s: int,
                 states: np.ndarray) -> tuple[np.ndarray, tuple[float, float]]:
        """Segment s's weighted errors (positions, then velocities) and its rollout's end."""
        rec = self.recording
        a = self.starts[s]
        b = self.starts[s + 1] if s + 1 < len(self.starts) else self.stop
        x, v = self.rollout(p, delay, a, b, states[s, 0], states[s, 1])
        last = b if s == len(self.starts) - 1 else b - 1  # a boundary sample counts once
        out = [(x[:last - a + 1] - rec.x[a:last + 1]) / self.sigma_x]
        if rec.v is not None:
            out.append((v[:last - a + 1] - rec.v[a:last + 1]) / self.sigma_v)
        return np.concatenate(out), (x[-1], v[-1])

    def _gap(self, end: tuple[float, float], start: np.ndarray) -> np.ndarray:
        """The weighted continuity gap between a segment's end and the next one's start."""
        return CONTINUITY_WEIGHT * np.array([(end[0] - start[0]) / self.sigma_x,
                                             (end[1] - start[1]) / self.sigma_v])

    def _pieces(self, z: np.ndarray) -> Optional[tuple[list, list]]:
        """(every segment's errors, every segment's end) at z; None if z is no plant."""
        try:
            p, delay = self.to_params(z[:self.n_global])
        except ValueError:  # e.g. mu_s < mu_k from rounding at a bound
            return None
        states = z[self.n_global:].reshape(-1, 2)
        pieces = [self._segment(p, delay, s, states) for s in range(len(self.starts))]
        return [e for e, _ in pieces], [end for _, end in pieces]

    def _assemble(self, z: np.ndarray, errors: list, ends: list) -> np.ndarray:
        states = z[self.n_global:].reshape(-1, 2)
        out = []
        for s, block in enumerate(errors):
            out.append(block)
            if s + 1 < len(self.starts):
                out.append(self._gap(ends[s], states[s + 1]))
        r = np.concatenate(out)
        return np.where(np.isfinite(r), r, 1e6)

    def residuals(self, z: np.ndarray) -> np.ndarray:
        """Every segment's weighted errors and continuity gaps at `z` (unknowns, states)."""
        pieces = self._pieces(z)
        self._last = (z.copy(), pieces)  # (the Jacobian at the same z starts from them)
        if pieces is None:
            return np.full(self.n_residuals, 1e6)
        return self._assemble(z, *pieces)

    def _shifted_states(self, z: np.ndarray, shifted: np.ndarray, errors: list, ends: list,
                        segments: list[int]) -> np.ndarray:
        """The residuals at `shifted`, which moves only the start states of `segments`.

        Those segments (no two adjacent) are rolled out again; every other block is kept.
        """
        p, delay = self.to_params(z[:self.n_global])
        states = shifted[self.n_global:].reshape(-1, 2)
        errors, ends = list(errors), list(ends)
        for s in segments:
            errors[s], ends[s] = self._segment(p, delay, s, states)
        return self._assemble(shifted, errors, ends)

    @property
    def n_residuals(self) -> int:
        """How many residuals there are."""
        n = self.stop - self.starts[0] + 1
        return n * (2 if self.recording.v is not None else 1) + 2 * (len(self.starts) - 1)

    def _blocks(self):
        """Per segment: (first sample, last sample counted, has a continuity pair)."""
        ends = list(self.starts[1:]) + [self.stop]
        for s, (a, b) in enumerate(zip(self.starts, ends, strict=True)):
            yield int(a), int(b if s == len(self.starts) - 1 else b - 1), s + 1 < len(self.starts)

    def row_samples(self) -> np.ndarray:
        """The sample index of each residual (a continuity pair: the next segment's first)."""
        per = 2 if self.recording.v is not None else 1
        rows = []
        for a, last, joined in self._blocks():
            rows += [np.arange(a, last + 1)] * per
            if joined:
                rows.append(np.full(2, last + 1))
        return np.concatenate(rows)

    def position_autocorrelation(self, residuals: np.ndarray) -> float:
        """The lag-1 autocorrelation of the position residuals, pooled over the segments."""
        per = 2 if self.recording.v is not None else 1
        row, products, squares = 0, 0.0, 0.0
        for a, last, joined in self._blocks():
            x = residuals[row:row + last - a + 1]
            products += float(x[1:] @ x[:-1])
            squares += float(x @ x)
            row += per * (last - a + 1) + (2 if joined else 0)
        return products / squares if squares > 0 else math.nan

    def jacobian(self, z: np.ndarray, step: float, high: np.ndarray) -> np.ndarray:
        """The residuals' Jacobian at `z` (dense), by forward differences grouped by sparsity.

        The step is relative (h = step max(1, |z|)), backwards where it would pass `high`. One
        rollout of every segment per global unknown, four for all the segment states (the x or
        v of every other segment at once: their residuals do not overlap). Dense, for scipy's
        exact trust-region solver: its iterative lsmr solver crawled along the weakly pinned
        direction (mass, stiffness and mu together) for hundreds of iterations where the exact
        one converges in tens.
        """
        if self._last is None or not np.array_equal(self._last[0], z):
            self.residuals(z)
        assert self._last is not None
        pieces = self._last[1]
        base = (self._assemble(z, *pieces) if pieces is not None
                else np.full(self.n_residuals, 1e6))
        n = len(z)
        h = step * np.where(z >= 0, 1.0, -1.0) * np.maximum(1.0, np.abs(z))
        h = np.where(z + h > high, -np.abs(h), h)
        pattern = self.sparsity().tocsc()
        J = np.zeros((len(base), n))
        k = self.n_global
        groups = [[j] for j in range(k)] + [list(range(k + first, n, 4)) for first in range(4)]
        for number, group in enumerate(groups):
            if not group:
                continue
            shifted = z.copy()
            shifted[group] += h[group]
            if number < k or pieces is None:  # a global unknown: every segment moves
                moved = self.residuals(shifted)
            else:  # one start state of every other segment: only those move
                moved = self._shifted_states(z, shifted, *pieces,
                                             [(j - k) // 2 for j in group])
            difference = moved - base
            for j in group:
                rows = pattern.indices[pattern.indptr[j]:pattern.indptr[j + 1]]
                J[rows, j] = difference[rows] / h[j]
        return J

    def sparsity(self) -> sparse.csr_matrix:
        """Which unknowns each residual depends on (for the sparse finite differences).

        Built once per problem (its structure does not change), as coordinates.
        """
        if self._pattern is not None:
            return self._pattern
        per = 2 if self.recording.v is not None else 1
        ends = list(self.starts[1:]) + [self.stop]
        rows, columns = [], []

        def block(first: int, count: int, states: range) -> None:
            wanted = np.concatenate((np.arange(self.n_global), np.asarray(states)))
            rows.append(np.repeat(np.arange(first, first + count), len(wanted)))
            columns.append(np.tile(wanted, count))
        row = 0
        for s, (a, b) in enumerate(zip(self.starts, ends, strict=True)):
            last = b if s == len(self.starts) - 1 else b - 1
            count = (last - a + 1) * per
            block(row, count, range(self.n_global + 2 * s, self.n_global + 2 * s + 2))
            row += count
            if s + 1 < len(self.starts):
                block(row, 2, range(self.n_global + 2 * s, self.n_global + 2 * s + 4))
                row += 2
        shape = (self.n_residuals, self.n_global + 2 * len(self.starts))
        r, c = np.concatenate(rows), np.concatenate(columns)
        self._pattern = sparse.csr_matrix((np.ones(len(r), dtype=np.int8), (r, c)),
                                          shape=shape)
        return self._pattern


def _damping_scale(p: OscillatorParams) -> float:
    """What the fitted sigma_1 fraction multiplies: the bound, or 1e3 N s/m without one."""
    bound = dissipativity_bound(p)
    return bound if math.isfinite(bound) else 1e3


def _steady_bristle(p: OscillatorParams, x: float, v: float, rec: Recording, delay: float,
                    t: float) -> float:
    """A LuGre segment's initial bristle deflection: steady slip, or holding the force."""
    belt = (float(rec.base_velocity.at(np.array([t - delay]))[0])
            if rec.base_velocity is not None else p.base_velocity)
    v_rel = belt - v
    f_c, f_s = p.mu_kinetic * p.normal_force, p.mu_static * p.normal_force
    if abs(v_rel) > p.stick_band:
        g = stribeck_curve(abs(v_rel), f_c, f_s - f_c, p.stribeck_velocity,
                           p.stribeck_exponent)
        return math.copysign(g, v_rel) / p.bristle_stiffness
    force = float(rec.force.at(np.array([t - delay]))[0])
    held = max(-f_s, min(f_s, p.stiffness * x - force))
    return held / p.bristle_stiffness


