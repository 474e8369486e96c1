"""Dry-friction oscillator with a moving base (Andreaus & Casini, J. Sound Vib. 2001).

`friction_osc_ros.dynamics` and `friction_osc_ros.analysis` are pure numpy/scipy; the ROS 2 layer
lives in `friction_osc_ros.ros` and is imported only by the executables (but for its CDR codec,
`ros/cdr.py`: plain Python, which the log reader uses too).
"""
__version__ = '0.1.0'
