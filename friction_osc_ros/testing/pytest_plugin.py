"""pytest plugin (entry point `pytest11`): the `friction_plant` fixture for controller tests.

def test_my_controller_stops_the_hunting(friction_plant):
result = friction_plant.run('config/scenarios/pid_hunting.yaml',
controller='ros2 run my_pkg my_controller')
assert result.passed, friction_plant.summary(result)
"""
import os
from typing import Any, Callable, Optional, Union

import pytest
import yaml

from ..scenario import Scenario, ScenarioResult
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
        self.runs += 1
        folder = os.path.join(self.log_dir, f'run{self.runs}')
        os.makedirs(folder, exist_ok=True)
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

    @staticmethod
    def summary(result: ScenarioResult) -> str:
        """One line per assessment, what ended the run, the log (for assertion messages)."""
        return result.summary()


@pytest.fixture
def friction_plant(tmp_path: Any) -> FrictionPlant:
    """A `FrictionPlant` whose logs and reports go to the test's temporary directory."""
    return FrictionPlant(str(tmp_path))
