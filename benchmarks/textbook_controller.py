"""A textbook rclpy controller, as a new user writes one: message objects,
`create_subscription`, `rclpy.spin` (the SingleThreadedExecutor) - bench_scenarios' peer of
demo_controller (EventsExecutor, raw CDR). F = -0.8 x'."""
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64


class Textbook(Node):
    def __init__(self) -> None:
        super().__init__('textbook_controller')
        self.publisher = self.create_publisher(Float64, 'force_command', 10)
        self.create_subscription(JointState, 'joint_states', self.on_state, 10)

    def on_state(self, msg: JointState) -> None:
        self.publisher.publish(Float64(data=-0.8 * msg.velocity[0]))


def main() -> None:
    rclpy.init()
    node = Textbook()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
