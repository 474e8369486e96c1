"""The per-step message sequence of the plant, once: what a state's step publishes, in order.

sim_node's outputs publish it and the in-process log writer records it, so a log of either
holds the same messages at the same stamps. Each item is (topic, CDR bytes, stamp [ns]).
"""
import math
from typing import Container, Iterator, NamedTuple, Optional, Protocol, Sequence

from . import cdr
from .topics import (
    ACTUATOR_COMMAND,
    ACTUATOR_FORCE,
    BELT_SPEED,
    BRISTLE_DEFLECTION,
    CLOCK,
    EVENTS,
    FRICTION,
    GROUND_TRUTH,
    JOINT_STATES,
    REFERENCE,
    STICK,
    Topic,
)

Message = tuple[Topic, bytes, int]


class PlantState(Protocol):
    """What a state's messages carry (an engine has it): x, v, friction, stick, bristle z."""

    @property
    def x(self) -> float: ...  # noqa: D102
    @property
    def v(self) -> float: ...  # noqa: D102
    @property
    def friction(self) -> float: ...  # noqa: D102
    @property
    def stick(self) -> bool: ...  # noqa: D102
    @property
    def bristle(self) -> Optional[float]: ...  # noqa: D102


class StateValues(NamedTuple):
    """A recorded state (a `PlantState` from a run's signals)."""

    x: float
    v: float
    friction: float
    stick: bool
    bristle: Optional[float]


def state_messages(ns: int, joint: str, state: PlantState, events: Sequence,
                   measured: Optional[tuple[float, float]], belt_speed: float,
                   reference: Optional[tuple[float, float]], has: Container[Topic],
                   origin_ns: int = 0) -> Iterator[Message]:
    """The messages of one state, stamped `ns`, in the order they are published.

    /clock; the inputs a controller reads with the state, stamped with the state's stamp and
    before it (the reference, the belt speed in effect: a controller matches them to the state
    by the exact stamp); the transitions that led here (stamped at their times from
    `origin_ns`); the exact and the measured state (`measured` None: the sensors delivered no
    sample); friction, stick and (LuGre) the bristle deflection. Only the topics in `has`.
    """
    friction = state.friction
    if CLOCK in has:
        yield CLOCK, cdr.clock(ns), ns
    if reference is not None and REFERENCE in has:
        yield REFERENCE, cdr.joint_state(ns, joint, reference[0], reference[1], math.nan), ns
    yield BELT_SPEED, cdr.twist_x(ns, joint, belt_speed), ns
    for event in events:
        event_ns = origin_ns + round(event.t * 1e9)
        yield EVENTS, cdr.joint_state(event_ns, event.kind, event.x, event.v, friction,
                                      frame_id=joint), event_ns
    yield GROUND_TRUTH, cdr.joint_state(ns, joint, state.x, state.v, friction), ns
    if measured is not None:
        yield JOINT_STATES, cdr.joint_state(ns, joint, measured[0], measured[1], friction), ns
    yield FRICTION, cdr.wrench_x(ns, joint, friction), ns
    yield STICK, cdr.boolean(state.stick), ns
    if state.bristle is not None and math.isfinite(state.bristle) and BRISTLE_DEFLECTION in has:
        yield BRISTLE_DEFLECTION, cdr.float64(state.bristle), ns


def actuation_messages(ns: int, joint: str, command: float, applied: float) -> Iterator[Message]:
    """The actuator model's command in effect and the force it applies, stamped `ns`."""
    yield ACTUATOR_COMMAND, cdr.wrench_x(ns, joint, command), ns
    yield ACTUATOR_FORCE, cdr.wrench_x(ns, joint, applied), ns
