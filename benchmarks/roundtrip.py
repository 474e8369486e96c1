"""The floor of a plant-controller round trip: two bare rclpy nodes in two processes.

A JointState goes out, a Float64 comes back, N times; each side either spins a
SingleThreadedExecutor, spins rclpy's EventsExecutor (with a timeout) or waits on the
subscription with the package's SubscriptionWaiter. Run it in its own process (it calls
rclpy.init()): `python roundtrip.py executor|events|waitset N`.
"""
import multiprocessing
import statistics
import sys
import time

WARMUP = 300


def _endpoint(name: str, mode: str, sub_type, sub_topic: str, pub_type, pub_topic: str,
              on_message):
    import rclpy
    from rclpy.event_handler import SubscriptionEventCallbacks
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.experimental import EventsExecutor

    from friction_osc_ros.ros.qos import topic_qos
    from friction_osc_ros.ros.waitset import LoopThreadGroup, SubscriptionWaiter

    node = rclpy.create_node(name)
    publisher = node.create_publisher(pub_type, pub_topic, topic_qos())
    if mode == 'waitset':
        subscription = node.create_subscription(
            sub_type, sub_topic, lambda msg: on_message(msg, publisher), topic_qos(),
            callback_group=LoopThreadGroup(),
            event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))
        waiter = SubscriptionWaiter(node.context)
        waiter.add(subscription)
        return node, publisher, subscription, waiter.wait
    subscription = node.create_subscription(
        sub_type, sub_topic, lambda msg: on_message(msg, publisher), topic_qos())
    executor = EventsExecutor() if mode == 'events' else SingleThreadedExecutor()
    executor.add_node(node)
    return node, publisher, subscription, lambda timeout: executor.spin_once(timeout_sec=timeout)


def _controller(mode: str) -> None:
    import rclpy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    rclpy.init()
    answer = Float64()

    def on_state(msg, publisher):
        answer.data = -0.8 * msg.velocity[0]
        publisher.publish(answer)

    _, _, _, wait = _endpoint('roundtrip_controller', mode, JointState, 'roundtrip_state',
                              Float64, 'roundtrip_command', on_state)
    try:
        while rclpy.ok():
            wait(0.1)
    except Exception:  # terminated: rclpy's signal handler shut the context down mid-wait
        if rclpy.ok():
            raise


def measure(mode: str, n: int) -> float:
    """Median of 5 batches of the round-trip time [s] with `mode` on both sides."""
    import rclpy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    controller = multiprocessing.get_context('spawn').Process(target=_controller, args=(mode,),
                                                               daemon=True)
    controller.start()
    rclpy.init()
    answers: list[float] = []
    node, publisher, subscription, wait = _endpoint(
        'roundtrip_plant', mode, Float64, 'roundtrip_command', JointState, 'roundtrip_state',
        lambda msg, _: answers.append(msg.data))
    try:
        deadline = time.monotonic() + 30.0
        while (publisher.get_subscription_count() == 0
               or subscription.get_publisher_count() == 0):
            if time.monotonic() > deadline:
                raise RuntimeError('the controller process was not discovered within 30 s')
            time.sleep(0.05)
        time.sleep(1.0)
        state = JointState(name=['mass'], position=[0.0], velocity=[0.0], effort=[0.0])

        def batch(count: int) -> float:
            start = time.perf_counter()
            for _ in range(count):
                before = len(answers)
                state.velocity[0] = float(before)
                publisher.publish(state)
                while len(answers) == before:
                    wait(1.0)
            return (time.perf_counter() - start) / count

        batch(WARMUP)
        return statistics.median(batch(n // 5) for _ in range(5))
    finally:
        controller.terminate()
        controller.join()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    print(measure(sys.argv[1], int(sys.argv[2])))
