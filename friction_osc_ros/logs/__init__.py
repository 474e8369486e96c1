"""Reading our MCAP logs (and any rosbag2 MCAP with our topics) into numpy arrays, without ROS.

Reads with the `mcap` library: the summary first (indexed), and, when the file is damaged or has
no summary (a killed recorder), a forward scan that keeps every complete record before the damage
and says so in `warnings`. With the index, each chunk's one-joint JointStates and Bools are
decoded in bulk (`bulk`); anything else, and the scan, go message by message through a small
CDR reader (1.4 us a message against 7-12 us for mcap-ros2-support and rclpy).
"""
import json
from typing import Any, Callable, Iterable, Optional

import numpy as np

from ..dynamics import Event, OscillatorParams
from ..wire import topics as table
from ..wire.topics import role
from .bulk import _Columns, _load_indexed, _stick_at
from .reader import (
    _is_loaded,
    _open,
    _summary,
    ChannelInfo,
    channels,
    held_at,
    iter_messages,
    LogData,
    LogError,
    params_from_metadata,
    read_metadata,
    read_series,
    step_lateness,
    TIME_BASES,
    time_span,
)

__all__ = ['ChannelInfo', 'channels', 'held_at', 'iter_messages', 'load_log', 'LogData',
           'LogError', 'params_from_metadata', 'read_metadata', 'read_series', 'step_lateness',
           'TIME_BASES', 'time_span']


def load_log(path: str, time_base: str = 'log', start: Optional[float] = None,
             end: Optional[float] = None, progress: Optional[Callable] = None,
             ground_truth: bool = False) -> LogData:
    """Read states (joint_states), stick flags, events and (LuGre) bristle deflections of a log.

    Parameters
    ----------
    path : str
        MCAP file.
    ground_truth : bool
        Read the exact state (`ground_truth/joint_states`) instead of what the sensors measured
        (`joint_states`; the two are equal without sensor realism).
    time_base : {'log', 'header'}
        Message log time, or the header stamp of each message.
    start, end : float, optional
        Time window [s] relative to the time origin.
    progress : callable, optional
        Called with the total message count (None if unknown), then with each chunk of
        progress as ``progress(n)`` messages read.

    Raises
    ------
    LogError
        Not an MCAP file, unreadable, or without any state message.
    """
    state_role = table.GROUND_TRUTH if ground_truth else table.JOINT_STATES
    if time_base not in TIME_BASES:
        raise ValueError(f'`time_base` must be one of {TIME_BASES}, got {time_base!r}.')
    warnings: list[str] = []
    metadata = read_metadata(path, warnings)
    columns = _Columns(state_role, time_base, warnings)
    with _open(path) as f:
        summary = _summary(f, path, [])
        if summary is not None:
            _load_indexed(f, path, summary, columns, warnings, progress)
    if summary is None:  # no usable summary: the streaming scan (it says so in `warnings`)
        for message in iter_messages(path, _is_loaded, warnings, progress=progress):
            columns.message(*message)
    stamps, x, v, eff, stick_t, stick_v = columns.arrays()
    events = columns.events
    if not len(stamps):
        raise LogError(f'{path}: no {state_role.name} messages (is this a friction_osc_ros '
                       'log?)')
    if (np.diff(stamps) < 0).any():  # out of order in the file: sort (stable)
        order = np.argsort(stamps, kind='stable')
        stamps, x, v, eff = stamps[order], x[order], v[order], eff[order]
    stamps_ns, xs, vs, fs = stamps, x, v, eff
    origin = int(metadata.get('time_origin_ns', stamps_ns[0]))
    t = (stamps_ns - origin) * 1e-9
    stick = _stick_at(stamps_ns, stick_t, stick_v)
    names = channels(path, [])
    bristle = _bristle_at(path, names, stamps_ns, warnings)
    params = params_from_metadata(metadata)
    belt = _belt_at(path, names, stamps_ns, params, metadata, warnings)
    del stamps_ns
    mask: Any = slice(None)  # no copies without a window
    if start is not None or end is not None:
        inside = np.ones(len(t), dtype=bool)
        if start is not None:
            inside &= t >= start
        if end is not None:
            inside &= t <= end
        mask = inside
    ev = [Event((ns - origin) * 1e-9, kind, p0, v0) for ns, kind, p0, v0 in sorted(events)]
    ev = [e for e in ev if (start is None or e.t >= start) and (end is None or e.t <= end)]
    if not len(t[mask]):
        raise LogError(f'{path}: no states in the time window [{start}, {end}] s')
    return LogData(t[mask], xs[mask], vs[mask], fs[mask], stick[mask], ev, params, metadata,
                   list(dict.fromkeys(warnings)),  # each read of a damaged file says it once
                   None if bristle is None else bristle[mask],
                   None if belt is None else belt[mask])


def _bristle_at(path: str, names: Iterable[str], stamps: np.ndarray,
                warnings: list[str]) -> Optional[np.ndarray]:
    """z [m] at the state stamps (the recorder logs both at the state's time), or None."""
    found = [t for t in names if role(t) is table.BRISTLE_DEFLECTION]
    if not found:
        return None
    times, values = read_series(path, found[0], warnings)
    if not len(times):
        return None
    return np.interp(stamps, times, values)


def _belt_at(path: str, names: Iterable[str], stamps: np.ndarray,
             params: Optional[OscillatorParams], metadata: dict,
             warnings: list[str]) -> Optional[np.ndarray]:
    """The belt speed v0 [m/s] in effect at each state stamp, or None if unknown.

    From `base_velocity/state` (the belt speed the plant publishes every step); for a log
    without it, from the recorded `base_velocity` commands the plant would accept (finite,
    within max_base_velocity), held from the model's v0 on.
    """
    initial = params.base_velocity if params is not None else None
    by_role = {role(t): t for t in names}
    if table.BELT_SPEED in by_role:
        times, values = read_series(path, by_role[table.BELT_SPEED], warnings)
    elif table.BASE_VELOCITY in by_role:
        times, values = read_series(path, by_role[table.BASE_VELOCITY], warnings)
        limit = json.loads(metadata.get('parameters', '{}')).get('max_base_velocity', np.inf)
        keep = np.isfinite(values) & (np.abs(values) <= limit)
        times, values = times[keep], values[keep]
    else:
        times = values = np.empty(0)
    if not len(times):
        return None if initial is None else np.full(len(stamps), initial)
    return held_at(times, values, stamps, np.nan if initial is None else initial)


