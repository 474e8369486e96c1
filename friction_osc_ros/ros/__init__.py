"""ROS 2 layer: the plant node, MCAP recording and replay, the demo controller.

Thin adapters over `friction_osc_ros.dynamics`; nothing here holds physics.
"""
