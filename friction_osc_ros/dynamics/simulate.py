"""`simulate`: a whole trajectory from one of the steppable engines."""
from typing import Any, Callable, Optional

import numpy as np

from .constants import Status
from .engine import HybridEngine
from .event import EventEngine
from .lugre import LuGreEngine
from .params import OscillatorParams
from .records import Trajectory
from .switch import SwitchEngine
from .vocabulary import EngineMethod

ENGINES = {EngineMethod.SWITCH: SwitchEngine, EngineMethod.EVENT: EventEngine}


def make_engine(params: OscillatorParams, x0: float = 0.0, xdot0: float = 0.0,
                method: str = 'switch', compiled: Optional[bool] = None,
                **options: float) -> HybridEngine:
    """Build the steppable engine `method` ('switch' or 'event') at (x0, xdot0), t = 0.

    For ``friction_law='lugre'`` it is `LuGreEngine` whatever the method (a smooth model: there
    is no stick mode to switch into or to locate).

    `compiled`: None (the default) takes the compiled engine when numba is installed and it has
    the friction law (`kernel.CompiledSwitchEngine` for the switch method, `kernel.LAWS`;
    `kernel.CompiledEventEngine` for the event method, `kernel.EVENT_LAWS`: the event engine's
    Coulomb arcs are closed forms, exact in Python), each held to its pure-Python reference by
    tests; True requires it; False takes the pure-Python reference.
    """
    try:
        engine_class: Callable[..., HybridEngine] = ENGINES[EngineMethod(method)]
    except ValueError:
        raise ValueError(f'`method` must be one of {", ".join(EngineMethod)}, '
                         f'got {method!r}.') from None
    if params.law_traits.bristles:
        if compiled:
            raise ValueError('the lugre law has no compiled engine (`compiled=True`)')
        return LuGreEngine(params, x0=x0, xdot0=xdot0, **options)
    if compiled is not False:
        from . import kernel  # numba is imported on first use only
        laws = kernel.LAWS if method == 'switch' else kernel.EVENT_LAWS
        if compiled and params.friction_law not in laws:
            raise ValueError(f'`compiled=True`: the compiled {method} engine has the '
                             f'{", ".join(laws)} laws, not {params.friction_law!r}')
        if kernel.available() and params.friction_law in laws:
            engine_class = (kernel.CompiledSwitchEngine if method == 'switch'
                            else kernel.CompiledEventEngine)
        elif compiled:
            raise RuntimeError('`compiled=True` needs numba, which is not installed')
    return engine_class(params, x0=x0, xdot0=xdot0, **options)


def continue_engine(engine: HybridEngine, params: OscillatorParams,
                    method: str = 'switch') -> HybridEngine:
    """A new engine for `params` at `engine`'s state: t, x, x' (and z from LuGre to LuGre)."""
    if engine.bristle is not None and params.law_traits.bristles:
        return make_engine(params, engine.x, engine.v, method, t0=engine.t, z0=engine.bristle)
    return make_engine(params, engine.x, engine.v, method, t0=engine.t)


def simulate(params: OscillatorParams, duration: float, x0: float = 0.0, xdot0: float = 0.0,
             method: str = 'switch', sample_dt: Optional[float] = 0.01,
             **options: Any) -> Trajectory:
    """Simulate `duration` seconds from (x0 [m], xdot0 [m/s]) at constant inputs.

    Parameters
    ----------
    params : OscillatorParams
        The model.
    duration : float
        Length of the simulation [s], > 0.
    x0, xdot0 : float
        Initial position [m] and velocity [m/s].
    method : {'switch', 'event'}
        The switch model (the paper's, with its stick band) or the band-free event engine.
    sample_dt : float or None
        Output spacing [s]; None returns the solver's own points (steps and events).
    **options
        Passed to `make_engine` (``compiled``) and the engine (e.g. ``rtol``).

    Returns
    -------
    Trajectory
        Samples including t = 0, and the stick/slip events.

    Raises
    ------
    FloatingPointError
        If the engine fails (its message says why).
    """
    if not (np.isfinite(duration) and duration > 0):
        raise ValueError(f'`duration` must be positive and finite, got {duration!r}.')
    engine = make_engine(params, x0, xdot0, method, **options)
    start = (engine.t, engine.x, engine.v, engine.friction, engine.stick, engine.bristle)
    step = engine.advance_to(duration, sample_dt=sample_dt)
    if step.status == Status.FAILED:
        raise FloatingPointError(step.message)
    s = step.samples_after(start)
    return Trajectory(t=s.t, x=s.x, v=s.v, friction=s.friction, stick=s.stick,
                      events=step.events, params=params, bristle=s.bristle)
