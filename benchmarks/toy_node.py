"""The peers of sim_node in bench_node: rclpy nodes that publish what it does, with no physics.

`python toy_node.py RATE`: a RATE Hz rclpy timer publishing one JointState per tick from its
callback, spun by a SingleThreadedExecutor: what a plain rclpy node costs at the plant's rate
before any work (the CPU peer).
`python toy_node.py lockstep`: /clock, ground_truth/joint_states, joint_states, friction and
stick for every 1 ms step, packed by the plant's own CDR encoders and published on the rcl
handles as fast as it goes: what publishing alone allows a lockstep plant (the lockstep peer).
"""
import sys


def spin_timer(node, rate: float) -> None:
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    from friction_osc_ros.ros.qos import topic_qos
    publisher = node.create_publisher(JointState, 'joint_states', topic_qos())
    clock = node.get_clock()

    def tick() -> None:
        msg = JointState(name=['mass'], position=[0.0], velocity=[0.0], effort=[0.0])
        msg.header.stamp = clock.now().to_msg()
        publisher.publish(msg)

    node.create_timer(1.0 / rate, tick)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    executor.spin()


def publish_lockstep(node) -> None:
    from geometry_msgs.msg import WrenchStamped
    import rclpy
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Bool

    from friction_osc_ros.ros.qos import clock_qos, topic_qos
    from friction_osc_ros.wire import cdr
    qos = topic_qos()
    clock = node.create_publisher(Clock, '/clock', clock_qos()).handle
    truth = node.create_publisher(JointState, 'ground_truth/joint_states', qos).handle
    joint = node.create_publisher(JointState, 'joint_states', qos).handle
    friction = node.create_publisher(WrenchStamped, 'friction', qos).handle
    stick = node.create_publisher(Bool, 'stick', qos).handle
    k = 0
    while rclpy.ok():
        k += 1
        ns = k * 1_000_000
        clock.publish_raw(cdr.clock(ns))
        state = cdr.joint_state(ns, 'mass', 0.001 * k, 0.5, 0.8)
        truth.publish_raw(state)
        joint.publish_raw(state)
        friction.publish_raw(cdr.wrench_x(ns, 'mass', 0.8))
        stick.publish_raw(cdr.boolean(False))


def main() -> None:
    import rclpy
    from rclpy.executors import ExternalShutdownException
    rclpy.init()
    node = rclpy.create_node('toy_node')
    try:
        if sys.argv[1] == 'lockstep':
            publish_lockstep(node)
        else:
            spin_timer(node, float(sys.argv[1]))
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
