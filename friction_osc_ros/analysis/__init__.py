"""Analyses of the paper built on the dynamics core (pure numpy/scipy, no ROS)."""
from .cycles import Cycle, CycleTracker

__all__ = ['Cycle', 'CycleTracker']
