"""An in-process scenario run as an MCAP log, as sim_node records the same scenario.

The same channels, joint name, units and metadata (`wire.topics`, `ros.recorder.plant_metadata`)
and the same per-step messages (`wire.sequence`, which sim_node's outputs publish): the states,
the transitions at their times, the controller's answers on force_command, the command in
effect and the applied force. Needs rclpy (for the recorder's serializer of the channels'
schemas).
"""
import os

from ..ros import parameters
from ..ros.msgdefs import message_class
from ..ros.outputs import qos_of
from ..ros.recorder import McapRecorder, plant_metadata
from ..scenario import ScenarioResult
from ..scenario.stepper import Trace
from ..wire import cdr, topics
from ..wire.sequence import actuation_messages, state_messages, StateValues

#: The `node` of an in-process run's metadata (there is none).
IN_PROCESS = '(in-process)'


def settings_of(result: ScenarioResult, path: str) -> parameters.Settings:
    """The sim_node parameters of the same run through the ROS runner (`ros_run`)."""
    s = result.scenario
    seed = -1 if result.seed == s.seed else result.seed  # (the runner passes only another)
    values = dict(parameters.defaults(), scenario=os.path.abspath(s.path), record=True,
                  record_path=path, clock_check_timeout=0.0, seed=seed,
                  controller_name=result.controller)
    return parameters.settings(parameters.scenario_values(values, s))


def write_log(result: ScenarioResult, path: str, trace: Trace) -> None:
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
    joint = settings.joint_name
    n = len(sig['t'])
    for k in range(n):
        ns = round(sig['t'][k] * 1e9)
        state = StateValues(float(sig['x'][k]), float(sig['v'][k]), float(sig['friction'][k]),
                            bool(sig['stick'][k]), float(sig['bristle'][k]))
        measured = ((float(sig['x_measured'][k]), float(sig['v_measured'][k]))
                    if trace.delivered[k] else None)
        reference = (float(sig['reference'][k]), float(sig['reference_velocity'][k]))
        messages = list(state_messages(ns, joint, state, trace.arriving[k], measured,
                                       float(sig['base_velocity'][k]), reference, names))
        if not (k == n - 1 and k == s.steps):  # the last state: no command answers it
            if trace.asked[k]:
                messages.append((topics.FORCE_COMMAND,
                                 cdr.float64(float(sig['force_command'][k])), ns))
            messages += actuation_messages(ns, joint, float(sig['force_command'][k]),
                                           float(sig['force_applied'][k]))
        for topic, data, stamp in messages:
            recorder.write(names[topic], data, stamp)
    recorder.close({'friction_osc_ros_run': {'wall_time_s': f'{result.wall_time:.9g}'}})
    if recorder.error:
        raise OSError(recorder.error)
