"""The lockstep peer of sim_node: its five publications per 1 ms step, no physics, no bookkeeping.

`python toy_lockstep.py`: /clock, ground_truth/joint_states, joint_states, friction and stick,
packed by the plant's own CDR encoders and published on the rcl handles as fast as it goes;
what publishing alone allows a lockstep plant with the same probe.
"""


def main() -> None:
    from geometry_msgs.msg import WrenchStamped
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Bool

    from friction_osc_ros.ros import cdr
    from friction_osc_ros.ros.qos import clock_qos, topic_qos
    rclpy.init()
    node = rclpy.create_node('toy_lockstep_node')
    qos = topic_qos()
    clock = node.create_publisher(Clock, '/clock', clock_qos()).handle
    truth = node.create_publisher(JointState, 'ground_truth/joint_states', qos).handle
    joint = node.create_publisher(JointState, 'joint_states', qos).handle
    friction = node.create_publisher(WrenchStamped, 'friction', qos).handle
    stick = node.create_publisher(Bool, 'stick', qos).handle
    k = 0
    try:
        while rclpy.ok():
            k += 1
            ns = k * 1_000_000
            clock.publish_raw(cdr.clock(ns))
            state = cdr.joint_state(ns, 'mass', 0.001 * k, 0.5, 0.8)
            truth.publish_raw(state)
            joint.publish_raw(state)
            friction.publish_raw(cdr.wrench_x(ns, 'mass', 0.8))
            stick.publish_raw(cdr.boolean(False))
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
