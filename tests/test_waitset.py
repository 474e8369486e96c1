"""The loop thread's own wait set: callbacks run by the waiting thread, never by the executor."""
import threading
import time

from conftest import close, make_probe, wait_for
import pytest
from rclpy.event_handler import SubscriptionEventCallbacks
from std_msgs.msg import Float64

from friction_osc_ros.ros import waitset
from friction_osc_ros.ros.qos import topic_qos
from friction_osc_ros.ros.waitset import LoopThreadGroup, SubscriptionWaiter, WaitingCommandQueue

pytestmark = pytest.mark.ros


def _served(node, received):
    subscription = node.create_subscription(
        Float64, 'waitset_test', lambda msg: received.append((msg.data, threading.get_ident())),
        topic_qos(), callback_group=LoopThreadGroup(),
        event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))
    waiter = SubscriptionWaiter(node.context)
    waiter.add(subscription)
    return waiter


def test_messages_are_taken_by_the_waiting_thread_not_the_executor(rclpy_context):
    node, sender = make_probe(), make_probe()
    received: list = []
    waiter = _served(node, received)
    try:
        publisher = sender.create_publisher(Float64, 'waitset_test', topic_qos())
        assert wait_for(lambda: publisher.get_subscription_count() == 1, 10.0)
        for value in (1.0, 2.0, 3.0):
            publisher.publish(Float64(data=value))
        time.sleep(0.2)
        for _ in range(20):  # the executor passes over the group's subscription
            node.spin(0.01)
        assert received == []
        ran = 0
        deadline = time.monotonic() + 5.0
        while ran < 3 and time.monotonic() < deadline:
            ran += waiter.wait(0.5)
        assert [value for value, _ in received] == [1.0, 2.0, 3.0]
        assert {thread for _, thread in received} == {threading.get_ident()}
        kept = waiter._wait_set
        for _ in range(50):
            waiter.wait(0.0)
        assert kept is not None and waiter._wait_set is kept  # one, not one a wait
        publisher.publish(Float64(data=4.0))  # the kept wait set, after a close, is made anew
        waiter.close()
        assert wait_for(lambda: waiter.wait(0.1) == 1, 5.0) and received[-1][0] == 4.0
    finally:
        waiter.close()
        close(node)
        close(sender)


def test_wake_ends_a_wait_and_the_queue_reports_the_timeout(rclpy_context, monkeypatch):
    monkeypatch.setattr(waitset, 'MAX_WAIT', 60.0)  # only wake() can end the waits below early
    node = make_probe()
    waiter = _served(node, [])
    try:
        queue: WaitingCommandQueue[float] = WaitingCommandQueue(waiter)
        start = time.monotonic()
        assert not queue.wait(0.3, lambda: False)  # nothing arrives: time-out
        assert 0.25 < time.monotonic() - start < 2.0
        stop = threading.Event()
        threading.Timer(0.2, lambda: (stop.set(), queue.wake())).start()
        start = time.monotonic()
        assert not queue.wait(60.0, stop.is_set)  # woken, then interrupted
        assert time.monotonic() - start < 30.0
        queue.put(4.0)
        assert queue.wait(30.0, lambda: False) and queue.pop() == 4.0
    finally:
        close(node)


def test_an_answer_put_by_another_thread_ends_the_wait(rclpy_context, monkeypatch):
    monkeypatch.setattr(waitset, 'MAX_WAIT', 60.0)  # only the put's wake can end it early
    node = make_probe()
    waiter = _served(node, [])
    try:
        queue: WaitingCommandQueue[float] = WaitingCommandQueue(waiter)
        threading.Timer(0.2, queue.put, args=(7.0,)).start()  # e.g. the Foxglove server
        start = time.monotonic()
        assert queue.wait(60.0, lambda: False) and queue.pop() == 7.0
        assert time.monotonic() - start < 30.0
    finally:
        waiter.close()
        close(node)
