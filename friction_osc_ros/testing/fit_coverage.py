"""Do the fit's intervals cover the truth? Synthetic rigs with known parameters, refitted.

Each rig is `rigs.excitation` + `rigs.simulate_rig` of the same truth with its own seed (its own
excitation and independent sensor noise, `rigs.measured`), identified from the recording (the
samples a bag of it holds, without the bag's writing and reading); a parameter's 95 %
interval is `value +- 1.96 standard errors`. Over n rigs an honest interval covers the truth
about 0.95 n times (17-20 of 20 holds with probability 0.98).
"""
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
import multiprocessing
from typing import Sequence

from ..dynamics import OscillatorParams
from ..identification import identify
from ..identification.data import Recording, Series
from .rigs import excitation, measured, simulate_rig

#: The two-sided 95 % quantile of the standard normal.
Z95 = 1.959963984540054


@dataclass(frozen=True)
class RigFit:
    """One rig's fit: (value - truth) / standard error per parameter, and its warnings."""

    seed: int
    z: dict[str, float]
    delay: float
    warnings: tuple[str, ...]


def fit_rig(truth: OscillatorParams, seed: int, duration: float, delay: float,
            noise: tuple[float, float], law: str, names: Sequence[str], force: float = 0.3
            ) -> RigFit:
    """Simulate, record and identify one rig; the standardised error of each of `names`."""
    forces, belts = excitation(duration, seed, force=force)
    t, x, v = simulate_rig(truth, duration, delay, forces, belts)
    xm, vm = measured(x, v, noise, seed)  # as write_bag records them (the bag path: tested apart)
    recording = Recording(t, xm, vm, Series(*forces), Series(*belts), 'mass',
                          {'state': '/joint_states', 'command': '/force_command',
                           'base_velocity': '/base_velocity'})
    fit = identify(recording, law=law)
    z = {name: (getattr(fit.params, name) - getattr(truth, name)) / fit.standard_errors[name]
         for name in names}
    return RigFit(seed, z, fit.delay, tuple(fit.warnings))


def coverage(truth: OscillatorParams, seeds: Sequence[int], duration: float, delay: float,
             noise: tuple[float, float], law: str = 'coulomb',
             names: Sequence[str] = ('mu_static', 'mu_kinetic', 'mass', 'stiffness'),
             workers: int = 2) -> tuple[dict[str, int], list[RigFit]]:
    """How many of the rigs' 95 % intervals cover the truth, per name; and each rig's fit."""
    arguments = [(truth, seed, duration, delay, noise, law, tuple(names)) for seed in seeds]
    context = multiprocessing.get_context('spawn')  # no fork of a parent's threads
    with ProcessPoolExecutor(max(1, workers), mp_context=context) as pool:
        fits = list(pool.map(_fit_rig, arguments))
    counts = {name: sum(abs(f.z[name]) <= Z95 for f in fits) for name in names}
    return counts, fits


def _fit_rig(arguments: tuple) -> RigFit:
    return fit_rig(*arguments)
