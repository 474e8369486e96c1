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

__all__ = ['BifurcationDiagram', 'bifurcation_diagram', 'critical_base_velocity_numeric',
           'Cycle', 'CycleTracker', 'orbit_period', 'OrbitEvidence', 'transition_map',
           'TransitionMap', 'with_parameter']
