"""The pure scenario layer: spec and parser, assessment kinds, the plant, the stepper, verdicts.

The scenario stepper (`stepper.ScenarioStepper`) is the one per-step protocol that the
in-process runner and sim_node's scenario mode both drive.

No ROS: the runners that start and record the plant are `friction_osc_ros.testing`.
"""
from .assessments import closed_form_margin, evaluate, reference_of
from .kinds import (
    Assessment,
    AssessmentKind,
    AssessmentResult,
    ASSESSMENTS,
    Drawing,
    register,
)
from .plant import reference_at, reference_signals, ScenarioPlant
from .spec import (
    default_guard,
    load_realism,
    Profile,
    Realism,
    Scenario,
    ScenarioError,
    Segment,
)
from .stepper import (
    answers_summary,
    AnswerWatch,
    ControllerError,
    ControllerPort,
    describe_answers,
    Observation,
    ScenarioStepper,
    StepRecord,
)
from .verdicts import (
    BAD_SCENARIO,
    FAILED,
    INCOMPLETE,
    judge,
    not_evaluated,
    PASSED,
    ScenarioResult,
    transitions,
)

__all__ = ['answers_summary', 'AnswerWatch', 'Assessment', 'ASSESSMENTS', 'AssessmentKind',
           'AssessmentResult', 'BAD_SCENARIO', 'describe_answers',
           'closed_form_margin', 'ControllerError', 'ControllerPort', 'default_guard',
           'Drawing', 'evaluate', 'FAILED', 'INCOMPLETE', 'judge', 'load_realism',
           'not_evaluated', 'Observation', 'PASSED', 'Profile', 'reference_at',
           'reference_of', 'reference_signals', 'Realism', 'register', 'Scenario',
           'ScenarioError', 'ScenarioPlant', 'ScenarioResult', 'ScenarioStepper', 'Segment',
           'StepRecord', 'transitions']
