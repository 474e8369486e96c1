"""An in-process scenario run as an MCAP log, as sim_node records the same scenario.

The same channels, joint name, units and metadata (`wire.topics`, `ros.recorder.plant_metadata`).

What sim_node publishes at a step, this writes at the same stamp: /clock, the exact and the
measured state (a state only when the sensors delivered one), friction, stick, the belt speed,
the bristle deflection (LuGre), the transitions at their times, the controller's answers on
force_command, the command in effect and the applied force on actuator/command and
actuator/force. Needs rclpy (for the recorder's serializer of the channels' schemas).
"""
import math
import os

from ..ros import parameters
from ..ros.msgdefs import message_class
from ..ros.outputs import qos_of
from ..ros.recorder import McapRecorder, plant_metadata
from ..scenario import RunRecord, ScenarioResult
from ..wire import cdr, topics

#: The `node` of an in-process run's metadata (there is none).
IN_PROCESS = '(in-process)'


def settings_of(result: ScenarioResult, path: str) -> parameters.Settings:
    """The sim_node parameters of the same run through the ROS runner (`ros_run`)."""
    s = result.scenario
    seed = -1 if result.seed == s.seed else result.seed  # (the runner passes only another)
    values = dict(parameters.defaults(), scenario=os.path.abspath(s.path), record=True,
                  record_path=path, clock_check_timeout=0.0, seed=seed)
    return parameters.settings(parameters.scenario_values(values, s))


def write_log(result: ScenarioResult, path: str, record: RunRecord) -> None:
    """Write the run at `path` (stamps are simulated time from 0)."""
    s, sig = result.scenario, result.signals
    settings = settings_of(result, path)
    recorder = McapRecorder(path, plant_metadata(settings, origin_ns=0, node=IN_PROCESS,
                                                  scenario=s))
    active = topics.active(lockstep=True, actuator=True, reference=s.has_reference,
                           bristles=s.params.law_traits.bristles, node=False)
    names = {t: t.resolved() for t in active}
    for t in active:
        recorder.add_topic(names[t], message_class(t.type), qos_of(t))

    def write(topic: topics.Topic, data: bytes, ns: int) -> None:
        recorder.write(names[topic], data, ns)

    joint = settings.joint_name
    events = iter(record.events)
    event = next(events, None)
    n = len(sig['t'])
    for k in range(n):
        ns = round(sig['t'][k] * 1e9)
        friction = float(sig['friction'][k])
        write(topics.CLOCK, cdr.clock(ns), ns)
        if topics.REFERENCE in names:  # before the state, as sim_node publishes it
            write(topics.REFERENCE, cdr.joint_state(ns, joint, float(sig['reference'][k]),
                                                    float(sig['reference_velocity'][k]),
                                                    math.nan), ns)
        while event is not None and event.t <= sig['t'][k] + 1e-12:
            event_ns = round(event.t * 1e9)
            write(topics.EVENTS, cdr.joint_state(event_ns, event.kind, event.x, event.v,
                                                 friction, frame_id=joint), event_ns)
            event = next(events, None)
        write(topics.GROUND_TRUTH, cdr.joint_state(ns, joint, sig['x'][k], sig['v'][k],
                                                   friction), ns)
        if record.delivered[k]:
            write(topics.JOINT_STATES, cdr.joint_state(
                ns, joint, sig['x_measured'][k], sig['v_measured'][k], friction), ns)
        write(topics.FRICTION, cdr.wrench_x(ns, joint, friction), ns)
        write(topics.STICK, cdr.boolean(bool(sig['stick'][k])), ns)
        write(topics.BELT_SPEED, cdr.float64(float(sig['base_velocity'][k])), ns)
        if topics.BRISTLE_DEFLECTION in names and math.isfinite(sig['bristle'][k]):
            write(topics.BRISTLE_DEFLECTION, cdr.float64(float(sig['bristle'][k])), ns)
        if k == n - 1 and k == s.steps:
            break  # the last state: no command answers it
        command = float(sig['force_command'][k])
        if record.asked[k]:
            write(topics.FORCE_COMMAND, cdr.float64(command), ns)
        write(topics.ACTUATOR_COMMAND, cdr.wrench_x(ns, joint, command), ns)
        write(topics.ACTUATOR_FORCE, cdr.wrench_x(ns, joint, float(sig['force_applied'][k])),
              ns)
    recorder.close()
    if recorder.error:
        raise OSError(recorder.error)
