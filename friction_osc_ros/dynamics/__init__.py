"""The oscillator's dynamics: parameters, friction laws, steppable engines, closed forms.

Pure numpy/scipy (no ROS). Typical use::

    from friction_osc_ros.dynamics import OscillatorParams, simulate, closed_form
    p = OscillatorParams(mu_static=1.0, mu_kinetic=0.8, base_velocity=0.5)
    traj = simulate(p, duration=100.0, method='event')
    closed_form.steady_stick_duration(p)
"""
from . import closed_form
from .constants import Mode, Status
from .engine import HybridEngine
from .event import EventEngine
from .friction import CoulombLaw, ExponentialLaw, FrictionLaw, make_law, StribeckLaw
from .laws import LAW_TRAITS, LawKind, LawTraits, SlipCurve, stribeck_curve
from .lugre import dissipativity_violation, DissipativityWarning, LuGreEngine
from .params import FRICTION_LAWS, OscillatorParams, UNITS
from .records import Advance, Event, Samples, Trajectory
from .simulate import continue_engine, ENGINES, make_engine, simulate
from .switch import SwitchEngine
from .vocabulary import EngineMethod, ExitCode, Verdict

__all__ = [
    'Advance', 'closed_form', 'continue_engine', 'CoulombLaw', 'dissipativity_violation',
    'DissipativityWarning', 'EngineMethod', 'ExitCode', 'Verdict',
    'ENGINES', 'Event', 'EventEngine', 'ExponentialLaw', 'FRICTION_LAWS', 'FrictionLaw',
    'HybridEngine', 'LAW_TRAITS', 'LawKind', 'LawTraits', 'LuGreEngine', 'make_engine',
    'make_law', 'Mode', 'OscillatorParams', 'Samples', 'simulate', 'SlipCurve', 'Status',
    'stribeck_curve', 'StribeckLaw', 'SwitchEngine', 'Trajectory', 'UNITS',
]
