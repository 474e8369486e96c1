"""Controller tests as a product: scenarios, realism, verdicts (see config/scenarios/).

Use::

    from friction_osc_ros.testing import Scenario, run_scenario
    result = run_scenario(Scenario.load('config/scenarios/pid_hunting.yaml'),
                          controller=lambda t, x, v: 3.0 * (0.8 - x))
    result.passed, [(a.name, a.value, a.limit) for a in result.assessments]

Pure numpy/scipy for a Python controller; writing a log (`log_path`) needs rclpy. A campaign
(`run_campaign`) runs a scenario over the rig's uncertainty (see friction_osc_ros.campaign).
"""
from ..scenario import (
    AssessmentResult,
    BAD_SCENARIO,
    FAILED,
    INCOMPLETE,
    PASSED,
    Profile,
    Scenario,
    ScenarioError,
    ScenarioResult,
)
from .campaign import CampaignResult, run_campaign, SerialExecutor
from .junit import campaign_junit_xml, junit_xml
from .run import run_scenario

__all__ = ['AssessmentResult', 'BAD_SCENARIO', 'campaign_junit_xml', 'CampaignResult', 'FAILED',
           'INCOMPLETE', 'junit_xml', 'PASSED', 'Profile', 'run_campaign', 'run_scenario',
           'Scenario', 'ScenarioError', 'ScenarioResult', 'SerialExecutor']
