"""Probe-side helpers: subscribe and collect, call services and parameters of the plant."""
import time

from conftest import wait_for
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64

from friction_osc_ros.ros.qos import topic_qos

NODE = '/friction_oscillator'


class Plant:
    """The probe's view of a running sim_node."""

    def __init__(self, probe):
        self.probe = probe
        self.states: list[JointState] = []
        self.events: list[JointState] = []
        self.sticks: list[bool] = []
        self.diagnostics = []
        qos = topic_qos(1000)
        probe.create_subscription(JointState, 'joint_states', self.states.append, qos)
        probe.create_subscription(JointState, 'events', self.events.append, qos)
        probe.create_subscription(Bool, 'stick', lambda m: self.sticks.append(m.data), qos)
        from diagnostic_msgs.msg import DiagnosticArray
        probe.create_subscription(DiagnosticArray, 'diagnostics', self.diagnostics.append, qos)
        self.base_velocity = probe.create_publisher(Float64, 'base_velocity', qos)
        self.force = probe.create_publisher(Float64, 'force_command', qos)

    def wait(self, condition, timeout=10.0):
        return wait_for(condition, timeout, spin=self.probe.spin)

    def wait_ready(self, timeout=20.0, paused=False):
        if paused:
            assert self.wait(lambda: self.probe.count_publishers('/joint_states') > 0, timeout)
        else:
            assert self.wait(lambda: len(self.states) > 0, timeout), 'no joint_states'
        assert self.wait(lambda: self.force.get_subscription_count() > 0
                         and self.base_velocity.get_subscription_count() > 0, timeout)

    def spin_for(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.probe.spin(0.01)

    def call(self, srv_type, name, request, timeout=10.0):
        client = self.probe.create_client(srv_type, name)
        assert client.wait_for_service(timeout_sec=timeout), f'{name} not available'
        future = client.call_async(request)
        assert self.wait(future.done, timeout), f'{name} did not answer'
        self.probe.destroy_client(client)
        return future.result()

    def set_parameter(self, name, value):
        request = SetParameters.Request(parameters=[Parameter(name=name, value=_value(value))])
        return self.call(SetParameters, f'{NODE}/set_parameters', request).results[0]

    def get_parameter(self, name):
        result = self.call(GetParameters, f'{NODE}/get_parameters',
                           GetParameters.Request(names=[name]))
        v = result.values[0]
        return {ParameterType.PARAMETER_DOUBLE: v.double_value,
                ParameterType.PARAMETER_STRING: v.string_value,
                ParameterType.PARAMETER_BOOL: v.bool_value,
                ParameterType.PARAMETER_INTEGER: v.integer_value}.get(v.type)

    def diagnostic(self, status_name, key):
        for array in reversed(self.diagnostics):
            for status in array.status:
                if status.name == status_name:
                    for kv in status.values:
                        if kv.key == key:
                            return kv.value
        return None


def _value(value):
    if isinstance(value, bool):
        return ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=value)
    if isinstance(value, float):
        return ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
    if isinstance(value, int):
        return ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=value)
    return ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)


def stamp(msg):
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


def answer_each_state(plant, force_of_step, step_size=0.001, publisher=None, wrap=None):
    """Act as a lockstep controller: answer state k with force_of_step(k), once per k.

    State 0 is published before discovery completes, so it is answered unprompted once the
    plant subscribes. `publisher` and `wrap(force) -> message` send the answer another way
    (default: Float64 on force_command). Returns (answered steps, the subscription).
    """
    from sensor_msgs.msg import JointState
    publisher = plant.force if publisher is None else publisher
    wrap = (lambda force: Float64(data=force)) if wrap is None else wrap
    answered = []

    def answer(msg):
        k = round(stamp(msg) / step_size)
        if k not in answered:
            answered.append(k)
            publisher.publish(wrap(force_of_step(k)))

    subscription = plant.probe.create_subscription(JointState, 'joint_states', answer, 1000)
    assert plant.wait(lambda: publisher.get_subscription_count() > 0, 20.0)
    if 0 not in answered:
        answered.append(0)
        publisher.publish(wrap(force_of_step(0)))
    return answered, subscription
