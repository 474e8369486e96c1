"""Analyses of the paper built on the dynamics core (pure numpy/scipy, no ROS)."""
from .cycles import Cycle, CycleTracker
from .maps import (
                   bifurcation_diagram,
                   BifurcationDiagram,
                   critical_base_velocity_numeric,
                   orbit_period,
                   OrbitEvidence,
                   transition_map,
                   TransitionMap,
                   with_parameter,
)
from .motion import cycle_window, dissipated_energy, is_forced, transition_phases

__all__ = ['BifurcationDiagram', 'bifurcation_diagram', 'critical_base_velocity_numeric',
           'Cycle', 'CycleTracker', 'cycle_window', 'dissipated_energy', 'is_forced',
           'orbit_period', 'OrbitEvidence', 'transition_map', 'transition_phases',
           'TransitionMap', 'with_parameter']
