"""Offline plots of logs and trajectories (matplotlib, object-oriented; no ROS)."""
from .plots import (
                    plot_closed_form_overlay,
                    plot_hysteresis,
                    PLOT_KINDS,
                    plot_phase_3d,
                    plot_phase_portrait,
                    plot_poincare,
                    plot_time_histories,
)

__all__ = ['PLOT_KINDS', 'plot_closed_form_overlay', 'plot_hysteresis', 'plot_phase_3d',
           'plot_phase_portrait', 'plot_poincare', 'plot_time_histories']
