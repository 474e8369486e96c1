"""Recordings of a synthetic rig: known parameters, sensor noise and an input delay.

For the identification's tests and benchmarks, independent of the identification code: its own
input timeline and its own MCAP writing (mcap-ros2-support's writer from the message
definitions), any topics and joint names.
"""
from typing import Optional, Sequence

from mcap_ros2.writer import Writer
import numpy as np

from ..dynamics import make_engine, OscillatorParams
from ..ros.msgdefs import message_definition

Series = tuple[np.ndarray, np.ndarray]


def excitation(duration: float, seed: int, force: float = 0.15, hold: float = 0.4,
               belt: Sequence[float] = (0.3, 0.2, 0.4)) -> tuple[Series, Series]:
    """A random held force command and belt speed steps: (times, forces), (times, speeds)."""
    rng = np.random.default_rng(seed)
    force_t = np.arange(0.0, duration, hold)
    force_v = rng.uniform(-force, force, len(force_t))
    belt_t = np.linspace(0.0, duration, len(belt), endpoint=False)
    return (force_t, force_v), (belt_t, np.array(belt, dtype=float))


def simulate_rig(params: OscillatorParams, duration: float, delay: float, forces: Series,
                 belts: Series, rate: float = 1000.0,
                 method: str = 'switch') -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The plant's true (t, x, v) at `rate`; the inputs reach it `delay` s after their stamps."""
    t = np.arange(0.0, duration + 0.5 / rate, 1.0 / rate)
    points = [t[1:]] + [times + delay for times, _ in (forces, belts)]
    timeline = np.unique(np.concatenate(points))
    timeline = timeline[(timeline > 0) & (timeline <= t[-1])]
    engine = make_engine(params, method=method)
    xs, vs = [engine.x], [engine.v]
    sample = set(t[1:].tolist())
    previous = 0.0

    def held(series: Series, when: float) -> float:  # exact at a shifted breakpoint
        times, values = series
        index = np.searchsorted(times + delay, when, side='right') - 1
        return float(values[index]) if index >= 0 else 0.0

    for target in timeline.tolist():
        engine.advance_to(target, base_velocity=held(belts, previous),
                          external_force=held(forces, previous))
        previous = target
        if target in sample:
            xs.append(engine.x)
            vs.append(engine.v)
    return t, np.array(xs), np.array(vs)


def measured(x: np.ndarray, v: np.ndarray, noise: tuple[float, float], seed: int
             ) -> tuple[np.ndarray, np.ndarray]:
    """What the rig's sensors report: x and v with independent gaussian noise (stddevs)."""
    rng = np.random.default_rng(seed + 1)
    return x + rng.normal(0.0, noise[0], len(x)), v + rng.normal(0.0, noise[1], len(v))


def write_bag(path: str, t: np.ndarray, x: np.ndarray, v: np.ndarray, forces: Series,
              belts: Series, joint: str = 'mass', joints: Optional[list[str]] = None,
              state_topic: str = '/joint_states', command_topic: Optional[str] = '/force_command',
              base_topic: Optional[str] = '/base_velocity',
              noise: tuple[float, float] = (0.0, 0.0), seed: int = 0,
              origin_ns: int = 1_000_000_000) -> None:
    """A rosbag2-layout MCAP: JointState (several joints), Float64 inputs at their stamps."""
    joints = joints or [joint]
    xm, vm = measured(x, v, noise, seed)
    with open(path, 'wb') as f:
        writer = Writer(f)
        state = writer.register_msgdef('sensor_msgs/msg/JointState',
                                       message_definition('sensor_msgs/msg/JointState'))
        number = writer.register_msgdef('std_msgs/msg/Float64',
                                        message_definition('std_msgs/msg/Float64'))
        messages: list = []
        for k, when in enumerate(t):
            ns = origin_ns + round(when * 1e9)
            position = [0.1 * i for i in range(len(joints))]
            velocity = [0.0] * len(joints)
            where = joints.index(joint)
            position[where], velocity[where] = float(xm[k]), float(vm[k])
            msg = {'header': {'stamp': {'sec': ns // 1_000_000_000,
                                        'nanosec': ns % 1_000_000_000}, 'frame_id': ''},
                   'name': list(joints), 'position': position, 'velocity': velocity,
                   'effort': [0.0] * len(joints)}
            messages.append((ns, 0, state_topic, state, msg))
        wrench = writer.register_msgdef('geometry_msgs/msg/WrenchStamped',
                                        message_definition('geometry_msgs/msg/WrenchStamped'))
        for topic, (times, values) in ((command_topic, forces), (base_topic, belts)):
            if topic is None:
                continue
            for when, value in zip(times, values, strict=True):
                ns = origin_ns + round(when * 1e9)
                if topic.endswith(':wrench'):  # a WrenchStamped command, force.x
                    stamp = {'sec': ns // 1_000_000_000, 'nanosec': ns % 1_000_000_000}
                    msg = {'header': {'stamp': stamp, 'frame_id': joint},
                           'wrench': {'force': {'x': float(value), 'y': 0.0, 'z': 0.0},
                                      'torque': {'x': 0.0, 'y': 0.0, 'z': 0.0}}}
                    messages.append((ns, 1, topic[:-len(':wrench')], wrench, msg))
                else:
                    messages.append((ns, 1, topic, number, {'data': float(value)}))
        for ns, _, topic, schema, msg in sorted(messages, key=lambda m: (m[0], m[1])):
            writer.write_message(topic, schema, msg, log_time=ns, publish_time=ns)
        writer.finish()
