"""The pure scenario layer: spec and parser, realism files, the plant, the verdicts.

The scenario plant is the one that sim_node's scenario mode and the in-process runner both step.

No ROS: the runners that start and record the plant are `friction_osc_ros.testing`.
"""
from .plant import reference_at, reference_signals, RunRecord, ScenarioPlant
from .spec import (
    Assessment,
    default_guard,
    load_realism,
    Profile,
    Realism,
    Scenario,
    ScenarioError,
    Segment,
)
from .verdicts import (
    AssessmentResult,
    BAD_SCENARIO,
    closed_form_margin,
    evaluate,
    FAILED,
    INCOMPLETE,
    judge,
    not_evaluated,
    PASSED,
    ScenarioResult,
    transitions,
)

__all__ = ['Assessment', 'AssessmentResult', 'BAD_SCENARIO', 'closed_form_margin',
           'default_guard', 'evaluate',
           'FAILED', 'INCOMPLETE', 'judge', 'load_realism', 'not_evaluated', 'PASSED', 'Profile',
           'reference_at', 'reference_signals', 'Realism', 'RunRecord', 'Scenario',
           'ScenarioError', 'ScenarioPlant', 'ScenarioResult', 'Segment', 'transitions']
