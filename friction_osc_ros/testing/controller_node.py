"""controller_node: an in-process controller (`python:MODULE:FACTORY(ARGS)`) as a ROS 2 node.

    ros2 run friction_osc_ros controller_node --ros-args -p reference:=true -p controller:=\
    "python:friction_osc_ros.testing.controllers:pid_coulomb(20.0, 5.0, 6.0, 0.001, 0.6)"

The same law over DDS that `friction_osc_test --controller python:...` runs in-process: each
measured state (`joint_states`), matched by its stamp with the belt speed in effect
(`base_velocity/state`) and, with `reference:=true`, the scenario's reference (`reference`),
is answered with `force = controller(t, x, v, obs)` on `force_command` (t the state's stamp
[s]). Against sim_node in lockstep it is the in-process run step for step
(tests/test_scenarios_ros.py); in realtime it is judged on the wall clock. A controller that
raises ends the node (exit 1): the plant then ends the run as 3.
"""
import math
from typing import Any, Optional

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from std_msgs.msg import Float64

from ..ros.qos import topic_qos
from ..ros.runner import spin
from ..ros.stamped import StateInputs
from ..scenario import Observation
from ..wire import cdr
from ..wire.topics import FORCE_COMMAND
from .run import with_observation
from .specs import python_controller, UsageError


class ControllerNode(Node):
    """Answers every matched state with the force of a `python:` controller."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('controller_node', **kwargs)
        self.declare_parameter('controller', '', ParameterDescriptor(
            description='python:MODULE:FACTORY(ARGS), built once at start', read_only=True))
        self.declare_parameter('reference', False, ParameterDescriptor(
            description="Wait for each state's reference (a scenario that gives one)",
            read_only=True))
        spec = self.get_parameter('controller').value
        if not isinstance(spec, str) or not spec.startswith('python:'):
            raise UsageError(f'controller_node: the parameter controller must be '
                             f'python:MODULE:FACTORY(ARGS), got {spec!r}')
        self._control = with_observation(python_controller(spec))
        self._publisher = self.create_publisher(Float64, FORCE_COMMAND.name, topic_qos())
        StateInputs(self, self._answer, reference=bool(self.get_parameter('reference').value))

    def _answer(self, ns: int, inputs: dict[str, Any]) -> None:
        x, v = inputs['state']
        r, r_dot = inputs.get('reference', (math.nan, math.nan))
        force = self._control(ns * 1e-9, x, v, Observation(r, r_dot, inputs['belt']))
        self._publisher.publish(cdr.float64(float(force)))


def main(args: Optional[list[str]] = None) -> None:
    """Entry point of `ros2 run friction_osc_ros controller_node`."""
    spin(ControllerNode, args, 'controller_node', fatal=(UsageError,), exit_code=2,
         executor=EventsExecutor)  # (callbacks dispatched from rmw's events: demo_controller)


if __name__ == '__main__':
    main()
