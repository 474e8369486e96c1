"""pytest plugin (entry point `pytest11`): the `friction_plant` fixture for controller tests.

def test_my_controller_stops_the_hunting(friction_plant):
result = friction_plant.run('config/scenarios/pid_hunting.yaml',
controller='ros2 run my_pkg my_controller')
assert result.passed, friction_plant.summary(result)
"""
import os
from typing import Any, Callable, Optional, Union

import pytest

from ..scenario import Scenario, ScenarioResult
from .run import run_scenario


class FrictionPlant:
    """Runs scenarios against a Python callable or a ROS 2 controller command."""

    def __init__(self, log_dir: str) -> None:
        self.log_dir = log_dir
        self.runs = 0

    def run(self, scenario: Union[str, dict, Scenario],
            controller: Union[None, str, Callable[[float, float, float], float]] = None,
            seed: Optional[int] = None, **options: Any) -> ScenarioResult:
        """Run `scenario` (a path, a parsed dict or a Scenario); every run keeps its log."""
        if isinstance(scenario, str):
            scenario = Scenario.load(scenario)
        elif isinstance(scenario, dict):
            scenario = Scenario.from_dict(scenario, os.path.join(self.log_dir, 'scenario.yaml'))
        self.runs += 1
        log_path = os.path.join(self.log_dir, f'run{self.runs}', 'run.mcap')
        if isinstance(controller, str):
            from .ros_run import run_ros_scenario
            return run_ros_scenario(scenario, controller, seed=seed, log_path=log_path,
                                    verbose=False, **options)
        return run_scenario(scenario, controller=controller, seed=seed, **options)

    @staticmethod
    def summary(result: ScenarioResult) -> str:
        """One line per assessment (for assertion messages)."""
        lines = [f'{a.name}: {a.passed} value {a.value:.6g} limit {a.limit:.6g} ({a.message})'
                 for a in result.assessments]
        return '\n'.join(lines + ([result.message] if result.message else []))


@pytest.fixture
def friction_plant(tmp_path: Any) -> FrictionPlant:
    """A `FrictionPlant` whose logs go to the test's temporary directory."""
    return FrictionPlant(str(tmp_path))
