"""demo_controller: a controller under test that suppresses stick-slip by active damping.

Subscribes to joint_states, publishes force_command = -damping * x' (+ an optional offset), i.e.
viscous damping of the mass's motion: the stick-slip oscillation decays into steady sliding at
x = mu_k Fn / k, where v_rel = v0 never reaches zero (inside Gamma_s, eq. 9). Run it with
use_sim_time:=true against a lockstep plant with wait_for_command:=true for a deterministic loop.

It is also the example of a fast Python controller (README, "Fast Python controllers"): it is
spun by rclpy's EventsExecutor (its callbacks are dispatched from rmw's new-message events in
C++, not by a pass of Python over every entity of the node: bench_scenarios measures both);
it takes each state as its CDR bytes (a raw subscription) and reads the one number it needs
with `cdr.parse_joint_state` instead of having rclpy build a JointState object, and answers
with bytes (`cdr.float64`); the gain is read from a cache that the parameter callback keeps,
not with `get_parameter` per message.
"""
import math
from typing import Any, Optional

from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from ..wire import cdr
from .qos import topic_qos
from .runner import spin
from .stamped import StateInputs


class DemoController(Node):
    """Velocity feedback F = -damping x' on the plant's joint_states.

    With `relative_to_belt`: F = -damping (x' - v0), v0 the belt speed stamped with the state
    (matched by the exact stamp: `stamped.StateInputs`).
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('demo_controller', **kwargs)
        self.declare_parameter('damping', 0.8, ParameterDescriptor(
            description='Viscous gain on the mass velocity [N s/m]',
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=1e6, step=0.0)]))
        self.declare_parameter('enabled', True, ParameterDescriptor(
            description='Publish zero force when false (the open-loop baseline)'))
        self.declare_parameter('relative_to_belt', False, ParameterDescriptor(
            description="Damp the velocity relative to the belt, x' - v0 (v0 from "
            'base_velocity/state, matched to each state by its stamp)', read_only=True))
        self._gain: Optional[float] = None
        self._read_gain()
        self.add_post_set_parameters_callback(lambda _: self._read_gain())
        self._pub = self.create_publisher(Float64, 'force_command', topic_qos())
        if self.get_parameter('relative_to_belt').value:
            StateInputs(self, self._on_state_and_belt)
        else:
            self.create_subscription(JointState, 'joint_states', self._on_state, topic_qos(),
                                     raw=True)

    def _read_gain(self) -> None:
        """The gain the next answer uses: -damping, or None when disabled (force 0)."""
        enabled = self.get_parameter('enabled').value
        self._gain = -self.get_parameter('damping').value if enabled else None

    def _on_state(self, data: bytes) -> None:
        """Answer a state (its CDR bytes); one without a finite velocity gets force 0.

        Bytes that are no JointState (a raw publisher can send any) get no answer.
        """
        try:
            try:  # plain CDR of either byte order (Fast DDS sends little endian)
                v = cdr.parse_joint_state(data)[2]
            except cdr.CdrError:  # any other encapsulation: rclpy decodes it
                velocity = deserialize_message(data, JointState).velocity
                v = velocity[0] if len(velocity) else math.nan
        except Exception as error:  # struct.error, IndexError, rclpy's RMWError
            self.get_logger().warning(f'ignored {len(data)} bytes on joint_states that are no '
                                      f'sensor_msgs/JointState ({error})',
                                      throttle_duration_sec=1.0)
            return
        gain = self._gain
        self._pub.publish(cdr.float64(gain * v if gain is not None and math.isfinite(v)
                                      else 0.0))


    def _on_state_and_belt(self, ns: int, inputs: dict[str, Any]) -> None:
        """Answer a state matched with its belt speed: F = -damping (x' - v0)."""
        v, belt = inputs['state'][1], inputs['belt']
        gain = self._gain
        relative = v - belt
        self._pub.publish(cdr.float64(gain * relative if gain is not None
                                      and math.isfinite(relative) else 0.0))


def main(args: Optional[list[str]] = None) -> None:
    """Entry point of `ros2 run friction_osc_ros demo_controller`."""
    spin(DemoController, args, 'demo_controller', executor=EventsExecutor)


if __name__ == '__main__':
    main()
