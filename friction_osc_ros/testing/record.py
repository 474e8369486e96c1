"""A scenario run as an MCAP log in rosbag2's layout (the recorder's topics; needs rclpy)."""
import json
import math

from std_msgs.msg import Float64

from ..ros import messages
from ..ros.qos import topic_qos
from ..ros.recorder import McapRecorder, parameters_metadata
from ..scenario import ScenarioResult
from ..wire import cdr


def write_log(result: ScenarioResult, path: str) -> None:
    """Write the run's signals: measured and true joint states, friction, stick, events, forces.

    `joint_states` holds what the sensors delivered, `ground_truth/joint_states` the exact
    state, `force_command` the controller's commands and `actuator/force` (force.x) the force
    the actuator applied; stamps are simulated time from 0.
    """
    s, sig = result.scenario, result.signals
    params = dict(s.params.as_dict(), initial_position=s.initial_position,
                  initial_velocity=s.initial_velocity, engine=s.engine)
    extra = {'scenario': s.name, 'seed': str(result.seed), 'time_origin_ns': '0',
             'time_mode': 'lockstep', 'engine': s.engine, 'joint_name': 'mass',
             'sensors': json.dumps({k: repr(v) for k, v in s.sensors.items()}),
             'actuator': repr(s.actuator)}
    units = {name: '' for name in params}
    recorder = McapRecorder(path, {'friction_osc_ros': parameters_metadata(params, units,
                                                                           extra)})
    qos = topic_qos()
    for topic, cls in (('/joint_states', messages.JointState),
                       ('/ground_truth/joint_states', messages.JointState),
                       ('/friction', messages.WrenchStamped), ('/stick', messages.Bool),
                       ('/events', messages.JointState), ('/force_command', Float64),
                       ('/actuator/force', messages.WrenchStamped)):
        recorder.add_topic(topic, cls, qos)
    every = s.steps_per_command
    events = iter(result.log.events)
    event = next(events, None)
    for k in range(len(sig['t'])):
        ns = round(sig['t'][k] * 1e9)
        while event is not None and event.t <= sig['t'][k]:
            event_ns = round(event.t * 1e9)
            recorder.write('/events', cdr.joint_state(event_ns, event.kind, event.x, event.v,
                                                      sig['friction'][k], frame_id='mass'),
                           event_ns)
            event = next(events, None)
        truth = cdr.joint_state(ns, 'mass', sig['x'][k], sig['v'][k], sig['friction'][k])
        recorder.write('/ground_truth/joint_states', truth, ns)
        if math.isfinite(sig['x_measured'][k]) and math.isfinite(sig['v_measured'][k]):
            recorder.write('/joint_states', cdr.joint_state(
                ns, 'mass', sig['x_measured'][k], sig['v_measured'][k], sig['friction'][k]), ns)
        recorder.write('/friction', cdr.wrench_x(ns, 'mass', sig['friction'][k]), ns)
        recorder.write('/stick', cdr.boolean(bool(sig['stick'][k])), ns)
        if k % every == 0:
            recorder.write('/force_command', Float64(data=float(sig['force_command'][k])), ns)
        recorder.write('/actuator/force',
                       cdr.wrench_x(ns, 'mass', sig['force_applied'][k]), ns)
    recorder.close()
    if recorder.error:
        raise OSError(recorder.error)
