"""Verdicts of a scenario run: every assessment judged by its row, the result, the exit codes.

Pure (no ROS): the in-process and the ROS runner both use them.
"""
from dataclasses import dataclass, field
import math
from typing import Optional

import numpy as np

from ..dynamics import Event, ExitCode, Trajectory, Verdict
from .assessments import evaluate
from .kinds import Assessment, AssessmentResult
from .spec import Scenario
from .stepper import describe_answers

#: Exit codes of a run (and of `friction_osc_test`): `dynamics.ExitCode`.
PASSED, FAILED, BAD_SCENARIO, INCOMPLETE = (ExitCode.PASSED, ExitCode.FAILED,
                                            ExitCode.BAD_INPUT, ExitCode.INCOMPLETE)


@dataclass(repr=False)
class ScenarioResult:
    """The outcome of a run: verdicts, the recorded motion and every signal on the step grid."""

    scenario: Scenario
    seed: int
    assessments: list[AssessmentResult]
    log: Trajectory
    signals: dict[str, np.ndarray]
    exit_code: int
    message: str = ''
    log_path: Optional[str] = None
    versions: dict[str, str] = field(default_factory=dict)
    #: What controlled the run (a callable's name, a ROS command, 'none'), and how long the
    #: run took [s of wall time].
    controller: str = 'none'
    wall_time: float = math.nan
    #: Realtime timing: the age of the command in effect over the run (`answers_summary`).
    answers: Optional[dict[str, float]] = None

    @property
    def passed(self) -> bool:
        """True if the run completed and every assessment passed."""
        return self.exit_code == PASSED

    def summary(self) -> str:
        """The verdicts, one line each, then what ended the run and where its log is."""
        lines = [f'{self.scenario.name}: exit {int(self.exit_code)} ({len(self.assessments)} '
                 'assessments)']
        lines += [f'  {Verdict.of(a.passed)} {a.name}: value {a.value:.6g}, limit '
                  f'{a.limit:.6g} - {a.message}' for a in self.assessments]
        if self.answers is not None:
            lines.append(f'  {describe_answers(self.answers)}')
        if self.message:
            lines.append(f'  {self.message}')
        if self.log_path:
            lines.append(f'  log: {self.log_path}')
        return '\n'.join(lines)

    def __repr__(self) -> str:  # pytest shows it on a failed `assert result.passed`
        return f'<ScenarioResult {self.summary()}>'


def transitions(signals: dict[str, np.ndarray]) -> list[Event]:
    """Stick/slip transitions at the grid points where the stick flag changes."""
    stick = signals['stick']
    changes = np.flatnonzero(stick[1:] != stick[:-1]) + 1
    return [Event(float(signals['t'][i]), 'stick' if stick[i] else 'slip',
                  float(signals['x'][i]), float(signals['v'][i])) for i in changes]


def not_evaluated(a: Assessment, reason: str) -> AssessmentResult:
    """The result of an assessment that a run which did not complete could not judge.

    Its message is the reason's first line (the run's message has the whole of it, once).
    """
    first = reason.splitlines()[0] if reason else ''
    return AssessmentResult(a.name, a.kind, None, math.nan, math.nan, math.nan,
                            f'not evaluated: {first}')


def judge(signals: dict[str, np.ndarray], log: Trajectory,
          scenario: Scenario) -> tuple[list[AssessmentResult], int]:
    """Every assessment of a completed run, and its exit code: PASSED only if all passed."""
    results = [evaluate(a, signals, log, scenario) for a in scenario.assessments]
    return results, PASSED if all(r.passed for r in results) else FAILED
