"""Robustness campaigns (pure): the campaign file, its draws, the statistics of its verdicts.

The runner that executes the runs on an executor is `friction_osc_ros.testing.run_campaign`.
"""
from .spec import Campaign, CampaignError, FitPrior, Variation
from .stats import (
    logistic_boundary,
    requirement_met,
    sensitivity,
    separating_pair,
    wilson_interval,
)

__all__ = ['Campaign', 'CampaignError', 'FitPrior', 'logistic_boundary', 'requirement_met',
           'sensitivity', 'separating_pair', 'Variation', 'wilson_interval']
