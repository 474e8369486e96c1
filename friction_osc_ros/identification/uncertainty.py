"""The fit's uncertainty in its parameters file: written by `Fit.parameters_yaml`, read back here.

The file stays a sim_node parameters file: the covariance goes under a node of its own,
`friction_osc_identify`, that no plant is named after::

    friction_osc_identify:
      ros__parameters:
        fit.parameters: [mu_static, mu_kinetic]
        fit.mean: [1.02, 0.61]
        fit.covariance: [1.0e-4, 2.0e-5, 2.0e-5, 4.0e-5]   # row-major, [unit_i * unit_j]

Only parameters with a finite standard error are in it (what the data can pin).
"""
import math
from typing import Mapping, NamedTuple

import numpy as np

from ..yamlfile import FileError, read_yaml

#: The node key of the uncertainty block.
FIT_NODE = 'friction_osc_identify'


class Uncertainty(NamedTuple):
    """A multivariate normal over fitted parameters: names, mean and covariance."""

    names: tuple[str, ...]
    mean: np.ndarray
    covariance: np.ndarray


def uncertainty_yaml(names: tuple[str, ...], values: Mapping[str, float],
                     correlation: np.ndarray, errors: Mapping[str, float]) -> str:
    """The YAML block of the covariance (sigma_i sigma_j rho_ij) of the finite-error names."""
    keep = [i for i, name in enumerate(names) if math.isfinite(errors.get(name, math.inf))]
    sd = np.array([errors[names[i]] for i in keep])
    rho = np.nan_to_num(correlation[np.ix_(keep, keep)], nan=0.0) if keep else np.zeros((0, 0))
    np.fill_diagonal(rho, 1.0)
    covariance = rho * np.outer(sd, sd)
    listed = ', '.join(names[i] for i in keep)
    return '\n'.join([
        "# The fit's uncertainty (friction_osc_campaign `from_fit` reads it); no plant is",
        f'# named {FIT_NODE}, so sim_node ignores it. Covariance row-major.',
        f'{FIT_NODE}:', '  ros__parameters:',
        f'    fit.parameters: [{listed}]',
        f'    fit.mean: [{", ".join(repr(float(values[names[i]])) for i in keep)}]',
        f'    fit.covariance: [{", ".join(repr(float(c)) for c in covariance.ravel())}]', ''])


class FitFileError(FileError):
    """A fit file (friction_osc_identify's output) that is wrong: file, key, line as fields."""


def read_uncertainty(path: str) -> Uncertainty:
    """The uncertainty block of a `friction_osc_identify` output file.

    Raises
    ------
    FitFileError
        No block, a parameter listed twice, or sizes or values that make no covariance matrix.
    """
    data, _ = read_yaml(path, FitFileError)
    block = data.get(FIT_NODE) if isinstance(data, dict) else None
    params = block.get('ros__parameters') if isinstance(block, dict) else None
    if not isinstance(params, dict):
        raise FitFileError(path, f'no `{FIT_NODE}.ros__parameters` block (write the file with '
                           'friction_osc_identify of this version)')
    names, mean, flat = (params.get(k) for k in ('fit.parameters', 'fit.mean',
                                                  'fit.covariance'))
    if not (isinstance(names, list) and all(isinstance(n, str) for n in names)):
        raise FitFileError(path, 'must be a list of names', f'{FIT_NODE}.fit.parameters')
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise FitFileError(path, f'lists {twice[0]!r} more than once',
                           f'{FIT_NODE}.fit.parameters')
    k = len(names)
    try:
        mean_array = np.asarray(mean, dtype=float).reshape(k)
        covariance = np.asarray(flat, dtype=float).reshape(k, k)
    except (TypeError, ValueError):
        raise FitFileError(path, f'needs {k} numbers and `fit.covariance` {k * k}',
                           f'{FIT_NODE}.fit.mean') from None
    if not (np.isfinite(mean_array).all() and np.isfinite(covariance).all()):
        raise FitFileError(path, 'has a non-finite mean or covariance', FIT_NODE)
    if not np.allclose(covariance, covariance.T, rtol=1e-9, atol=0.0) \
            or (k and np.linalg.eigvalsh(covariance).min() < -1e-9 * max(1e-300,
                                                                         np.abs(covariance).max())):
        raise FitFileError(path, 'is not a symmetric positive semi-definite matrix',
                           f'{FIT_NODE}.fit.covariance')
    return Uncertainty(tuple(names), mean_array, covariance)
