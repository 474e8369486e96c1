"""The package's vocabularies beside the law registry: engine methods, exit codes, verdicts.

One definition each; every module, CLI and report takes its words from here.
"""
import enum
from typing import Optional


class EngineMethod(enum.StrEnum):
    """How the hybrid model is integrated (the `engine` parameter and scenario key)."""

    SWITCH = 'switch'  # the paper's switch model, fixed steps
    EVENT = 'event'  # exact stick/slip events


class ExitCode(enum.IntEnum):
    """Exit codes of a run, a campaign and the command-line tools."""

    PASSED = 0  # every assessment passed (a requirement met)
    FAILED = 1  # an assessment failed (a requirement not met)
    BAD_INPUT = 2  # the scenario, campaign or command line is wrong
    INCOMPLETE = 3  # the run could not complete


class Verdict(enum.StrEnum):
    """The word of one assessment's verdict."""

    PASS = 'PASS'
    FAIL = 'FAIL'
    ERROR = 'ERROR'  # not evaluated (never a pass)

    @classmethod
    def of(cls, passed: Optional[bool]) -> 'Verdict':
        """The word of a verdict: True PASS, False FAIL, None (not evaluated) ERROR."""
        return cls.ERROR if passed is None else cls.PASS if passed else cls.FAIL
