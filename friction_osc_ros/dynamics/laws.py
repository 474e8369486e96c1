"""The friction laws' registry and the Stribeck curve g(v): one table, one formula.

Adding a law means one row of `LAW_TRAITS` (and its slip curve in `friction.make_law`); the
engines, the analyses and the node ask the row, not the law's name.
"""
from dataclasses import dataclass
import enum
import math
from typing import Any

import numpy as np


class LawKind(enum.StrEnum):
    """The friction laws by name (the `friction_law` field and parameter)."""

    COULOMB = 'coulomb'
    EXPONENTIAL = 'exponential'
    STRIBECK = 'stribeck'
    LUGRE = 'lugre'


class SlipCurve(enum.StrEnum):
    """The shape of the slip friction over the relative speed."""

    CONSTANT = 'constant'  # Coulomb, eq. 4
    EXPONENTIAL = 'exponential'  # eq. 8
    STRIBECK = 'stribeck'  # g(v) plus viscous damping


@dataclass(frozen=True)
class LawTraits:
    """What the rest of the package needs to know of a law.

    Attributes
    ----------
    slip_curve : SlipCurve
        The slip friction's shape (for LuGre, that of steady slip).
    closed_form : bool
        The paper's closed forms hold (Coulomb: the arcs of eqs. 9-11, eqs. 12-13).
    bristles : bool
        A bristle state z (LuGre): its own engine, a stiffness check, the bristle topic.
    compiled_switch, compiled_event : bool
        The compiled kernel has the law for the switch and for the event method.
    """

    slip_curve: SlipCurve
    closed_form: bool = False
    bristles: bool = False
    compiled_switch: bool = False
    compiled_event: bool = False


LAW_TRAITS: dict[LawKind, LawTraits] = {
    LawKind.COULOMB: LawTraits(SlipCurve.CONSTANT, closed_form=True, compiled_switch=True),
    LawKind.EXPONENTIAL: LawTraits(SlipCurve.EXPONENTIAL, compiled_switch=True,
                                   compiled_event=True),
    LawKind.STRIBECK: LawTraits(SlipCurve.STRIBECK, compiled_switch=True, compiled_event=True),
    LawKind.LUGRE: LawTraits(SlipCurve.STRIBECK, bristles=True),
}
#: The law names, in the table's order.
FRICTION_LAWS: tuple[str, ...] = tuple(str(law) for law in LAW_TRAITS)


def traits(law: str) -> LawTraits:
    """The traits of the law named `law` (a `LawKind` or its string)."""
    return LAW_TRAITS[LawKind(law)]


def exp(value: Any) -> Any:
    """exp of a float (math, fast) or an array (numpy, for sampled output).

    The compiled kernels register math.exp for it (`kernel`, `lugre_kernel`), so that numba
    compiles the formulas below as they are.
    """
    return math.exp(value) if type(value) is float else np.exp(value)


def stribeck_curve(speed: Any, kinetic: Any, excess: Any, velocity: Any, exponent: Any) -> Any:
    """g = kinetic + excess exp(-(speed / velocity)^exponent) (LuGre 1995, eq. 3).

    The Stribeck curve at the relative speed abs(v_rel) = `speed` >= 0, with kinetic = F_C and
    excess = F_S - F_C in any one unit (N, or N over k or sigma_0), velocity = v_s in the
    speed's unit (m/s, or non-dimensional).
    """
    return kinetic + excess * exp(-(speed / velocity) ** exponent)


def stribeck_slope(speed: Any, excess: Any, velocity: Any, exponent: Any) -> Any:
    """dg/d speed of `stribeck_curve` (speed > 0)."""
    ratio = speed / velocity
    decay = excess * exp(-ratio ** exponent)
    return -decay * exponent * ratio ** (exponent - 1.0) / velocity
