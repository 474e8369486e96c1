"""pytest plugin (entry point `pytest11`): the `friction_plant` fixture for controller tests.

def test_my_controller_stops_the_hunting(friction_plant):
result = friction_plant.run('config/scenarios/pid_hunting.yaml',
controller='ros2 run my_pkg my_controller')
assert result.passed, friction_plant.summary(result)

def test_it_holds_over_the_rig(friction_plant):
friction_plant.campaign('config/campaigns/pid_hunting_robustness.yaml',
controller='python:my_pkg.control:make_controller()')   # fails below the pass rate
"""
from concurrent.futures import Executor
import os
from typing import Any, Callable, Optional, Union

import pytest
import yaml

from ..campaign import Campaign
from ..scenario import Scenario, ScenarioResult
from .campaign import CampaignResult
from .run import run_scenario


class FrictionPlant:
    """Runs scenarios against a Python callable or a ROS 2 controller command.

    Every run keeps its log (`run<N>/run.mcap`) and its HTML report (`run<N>/report.html`)
    under the test's `tmp_path`; the result's repr and `summary` name them.
    """

    def __init__(self, log_dir: str) -> None:
        self.log_dir = log_dir
        self.runs = 0

    def run(self, scenario: Union[str, dict, Scenario],
            controller: Union[None, str, list, Callable[..., float]] = None,
            seed: Optional[int] = None, report: bool = True, **options: Any) -> ScenarioResult:
        """Run `scenario` (a path, a parsed dict or a Scenario) against `controller`.

        A dict is written as `run<N>/scenario.yaml` first, so that a ROS run's plant reads
        it; `options` go to `run_scenario` (guard, command_wait_timeout).
        """
        folder = self._folder('run')
        if isinstance(scenario, str):
            scenario = Scenario.load(scenario)
        elif isinstance(scenario, dict):
            path = os.path.join(folder, 'scenario.yaml')
            with open(path, 'w', encoding='utf-8') as f:
                yaml.safe_dump(scenario, f, sort_keys=False)
            scenario = Scenario.load(path)
        result = run_scenario(scenario, controller=controller, seed=seed,
                              log_path=os.path.join(folder, 'run.mcap'), **options)
        if report:
            from .report import write_report
            write_report(result, os.path.join(folder, 'report.html'))
        return result

    def campaign(self, campaign: Union[str, dict, Campaign],
                 controller: Union[None, str, Callable[..., float]] = None,
                 executor: Optional[Executor] = None, check: bool = True,
                 **options: Any) -> CampaignResult:
        """Run a campaign (a path, a parsed dict or a Campaign) and assert its requirement.

        Its table, journal and report go to `campaign<N>/` under the test's `tmp_path`;
        `check=False` returns the result without asserting; `options` go to `run_campaign`.
        """
        from .campaign import run_campaign
        from .campaign_report import write_campaign_report
        folder = self._folder('campaign')
        if isinstance(campaign, str):
            campaign = Campaign.load(campaign)
        elif isinstance(campaign, dict):
            campaign = Campaign.from_dict(campaign, os.path.join(folder, 'campaign.yaml'))
        result = run_campaign(campaign, controller, executor,
                              out=os.path.join(folder, 'out'), **options)
        write_campaign_report(result, os.path.join(folder, 'report.html'))
        if check and not result.met:
            pytest.fail(f'{result.summary()}\n  report: {folder}/report.html', pytrace=False)
        return result

    def _folder(self, prefix: str) -> str:
        """A new `<prefix><N>/` under the test's temporary directory."""
        self.runs += 1
        folder = os.path.join(self.log_dir, f'{prefix}{self.runs}')
        os.makedirs(folder, exist_ok=True)
        return folder

    @staticmethod
    def summary(result: ScenarioResult) -> str:
        """One line per assessment, what ended the run, the log (for assertion messages)."""
        return result.summary()


@pytest.fixture
def friction_plant(tmp_path: Any) -> FrictionPlant:
    """A `FrictionPlant` whose logs and reports go to the test's temporary directory."""
    return FrictionPlant(str(tmp_path))
