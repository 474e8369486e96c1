"""What an engine produces: transitions, trajectories, and the samples of one advance (SI).

`Trajectory` is the record of a simulation and of a log alike; `Advance` is what one
`HybridEngine.advance_to` call returns, its samples built from a `Collector` on first access.
"""
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from .constants import Status
from .params import OscillatorParams


@dataclass(frozen=True)
class Event:
    """A stick/slip transition: time [s], kind ('stick' or 'slip'), position [m], x' [m/s]."""

    t: float
    kind: str
    x: float
    v: float


@dataclass
class Trajectory:
    """Sampled motion, SI units: the one record type of simulations, samples and logs.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Time [s].
    x : ndarray, shape (n,)
        Position [m].
    v : ndarray, shape (n,)
        Velocity x' [m/s].
    friction : ndarray, shape (n,)
        Friction force [N], positive along the belt's motion.
    stick : ndarray of bool, shape (n,)
        True where the mass sticks.
    events : list of Event
        Stick/slip transitions, in order.
    params : OscillatorParams or None
        The model that produced it, when known.
    metadata : dict
        Where it came from (a log's recorded metadata).
    warnings : list of str
        What could not be read (a damaged log).
    bristle : ndarray, shape (n,), or None
        Mean bristle deflection z [m] of the LuGre law (None for the other laws).
    base_velocity : ndarray, shape (n,), or None
        The belt speed v0 [m/s] in effect at each sample (a log's); None: ``params``' constant.
    """

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    friction: np.ndarray
    stick: np.ndarray
    events: list[Event] = field(default_factory=list)
    params: Optional[OscillatorParams] = None
    metadata: dict = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    bristle: Optional[np.ndarray] = None
    base_velocity: Optional[np.ndarray] = None

    def belt_speed(self) -> np.ndarray:
        """v0 [m/s] at each sample.

        The recorded belt speed, else the model's constant (0 if the model is unknown).
        """
        if self.base_velocity is not None:
            return self.base_velocity
        return np.full(len(self.t), self.params.base_velocity if self.params else 0.0)


#: The samples of one `advance_to` call (a Trajectory without events).
Samples = Trajectory


#: `Advance.status` values (`constants.Status`): the target was reached; the work budget ran
#: out first (the engine stopped at a piece boundary and can go on); the engine failed.
FINISHED, BUDGET, FAILED = Status.FINISHED, Status.BUDGET, Status.FAILED


@dataclass
class Collector:
    """The samples of one advance as the engine collects them (non-dimensional)."""

    dt: Optional[float]  # sample spacing, non-dimensional; None: the solver's own points
    next_index: Optional[int]  # index of the next grid sample (None without a grid)
    keep: bool = True  # False: no samples at all (advance_to(samples=False))
    chunks: list = field(default_factory=list)  # (t, x, y, lambda/k, stick) arrays per piece
    rows: list = field(default_factory=list)    # (t, x, y, lambda/k, stick) solver points
    bristle: list = field(default_factory=list)  # z [m] of each chunk (LuGre only)
    bristle_rows: list = field(default_factory=list)  # z [m] of each row (LuGre only)
    arcs: list = field(default_factory=list)  # closed-form pieces to sample (event engine)

    def build(self, omega: float, k: float, head: Optional[tuple] = None) -> Samples:
        """The samples in SI units, after `head` = (t, x, v, friction, stick, z) if given.

        Each column is written once into its final array (no concatenation of a copy).
        """
        chunks = list(self.chunks)
        if self.rows:
            chunks.append(tuple(np.array(column) for column in zip(*self.rows, strict=True)))
        first = 0 if head is None else 1
        if chunks:
            t, x, y, lam, stick = (c[0] if len(c) == 1 else np.concatenate(c)
                                   for c in zip(*chunks, strict=True))
        else:
            t = x = y = lam = stick = np.empty(0)
        columns = [np.empty(len(t) + first) for _ in range(4)]
        columns.append(np.empty(len(t) + first, dtype=bool))
        np.divide(t, omega, out=columns[0][first:])
        columns[1][first:] = x
        np.multiply(y, omega, out=columns[2][first:])
        np.multiply(lam, k, out=columns[3][first:])
        columns[4][first:] = stick
        if head is not None:
            for column, value in zip(columns, head[:5], strict=True):
                column[0] = value
        bristle = None
        if self.bristle or self.bristle_rows:
            bristle = np.concatenate(
                ([] if head is None else [np.array([head[5]], dtype=float)])
                + [np.broadcast_to(z, np.shape(c[0])).astype(float)
                   for z, c in zip(self.bristle, self.chunks, strict=True)]
                + [np.array(self.bristle_rows, dtype=float)])
        return Samples(t=columns[0], x=columns[1], v=columns[2], friction=columns[3],
                       stick=columns[4], bristle=bristle)




class Advance:
    """What one `advance_to` call produced.

    Attributes
    ----------
    events : list of Event
        Stick/slip transitions, in order.
    status : {'finished', 'budget', 'failed'}
        'finished': the target was reached; 'budget': `max_pieces` ran out first (the state is
        consistent at `t` < target; call again to go on); 'failed': the engine cannot go on
        (`message` says why; the state is the last good one).
    message : str
        Why the advance stopped early ('' when finished).
    samples : Samples
        Built on first access.
    """

    def __init__(self, collector: Collector, events: list[Event], omega: float,
                 k: float, status: Status = FINISHED, message: str = '') -> None:
        self.events = events
        self.status, self.message = status, message
        self._collector, self._omega, self._k = collector, omega, k
        self._samples: Optional[Samples] = None

    @property
    def samples(self) -> Samples:
        """Samples in (previous time, target], SI units."""
        if self._samples is None:
            self._samples = self._collector.build(self._omega, self._k)
        return self._samples

    def samples_after(self, head: tuple) -> Samples:
        """The samples after the row `head` = (t, x, v, friction, stick, z): a whole record."""
        return self._collector.build(self._omega, self._k, head)


