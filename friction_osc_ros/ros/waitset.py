"""Subscriptions served by a thread of the node through its own wait set, not the executor.

In wait_for_command lockstep the plant waits on every command and the controller on every
state; a realtime plant polls its command topics at every tick (`poll`: one take a topic,
no wait). Through an executor, each message costs a pass of the executor over all of
the node's entities (rebuilding its wait set in Python), and with Fast DDS the QoS event
handlers of a subscription wake the executor on every message too; the plant then hands the
command to its loop thread (the GIL twice). A thread waiting on the subscriptions itself costs
one `rcl_wait` and one take (benchmarks/bench_node.py measures the round trip both ways,
beside two bare rclpy nodes). Subscriptions served here have no QoS event handlers: reliable
keep-last topics with deep queues lose no messages. rclpy has no public wait-set class:
`_rclpy.WaitSet` is the one its own executors and `wait_for_message` use.
"""
import collections
from contextlib import ExitStack
import threading
from typing import Any, Optional, TypeVar

from rclpy.callback_groups import CallbackGroup
from rclpy.guard_condition import GuardCondition
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.subscription import Subscription

from .pacing import CommandQueue

T = TypeVar('T')

#: Longest single wait [s]: the caller re-checks its own conditions at least this often.
MAX_WAIT = 0.1
#: Most messages a topic's poll takes in one call (a subscription's queue depth).
MAX_TAKES = 1000


class LoopThreadGroup(CallbackGroup):
    """A callback group whose subscriptions the executor leaves alone.

    A `SubscriptionWaiter` takes their messages; any other entity in it runs on the executor.
    """

    def can_execute(self, entity: Any) -> bool:  # noqa: D102 (rclpy's CallbackGroup API)
        return not isinstance(entity, Subscription)

    def beginning_execution(self, entity: Any) -> bool:  # noqa: D102
        return not isinstance(entity, Subscription)

    def ending_execution(self, entity: Any) -> None:  # noqa: D102
        return None


class SubscriptionWaiter:
    """Waits on subscriptions and a wake-up guard condition; runs their callbacks in the caller.

    The wait set is made at the first `wait` and kept, with the rcl handles it waits on held
    (rclpy's executors make one at every wait); `close` frees it and releases them, and must
    come before the node is destroyed (from the thread that waits, when it ends).

    Parameters
    ----------
    context : rclpy.context.Context
        The node's context.
    """

    def __init__(self, context: Any) -> None:
        self._context = context
        self._subscriptions: list[Subscription] = []
        self._guard = GuardCondition(None, None, context=context)
        self._held = ExitStack()  # the wait set and the handles it waits on
        self._wait_set: Any = None
        #: Messages `poll(latest=...)` took and dropped (a flood), over the node's life.
        self.dropped = 0

    def add(self, subscription: Subscription) -> None:
        """Serve `subscription` (created in a `LoopThreadGroup`) from `wait`."""
        self.close()
        self._subscriptions.append(subscription)

    def wake(self) -> None:
        """End a `wait` in progress at once (thread-safe)."""
        self._guard.trigger()

    def wait(self, timeout: float) -> int:
        """Wait up to `timeout` s (at most `MAX_WAIT`), then run one callback a ready topic.

        One message a topic, as rclpy's executors take: while more are queued, the next wait
        returns at once. Returns how many callbacks ran (0: timed out or woken).
        """
        subscriptions = self._subscriptions
        wait_set = self._wait_set if self._wait_set is not None else self._open()
        wait_set.clear_entities()
        wait_set.add_guard_condition(self._guard.handle)
        for subscription in subscriptions:
            wait_set.add_subscription(subscription.handle)
        wait_set.wait(max(0, int(min(timeout, MAX_WAIT) * 1e9)))
        ready = wait_set.get_ready_entities('subscription')
        ran = 0
        for subscription in subscriptions:
            if subscription.handle.pointer in ready:
                message = self._take(subscription)
                if message is not None:
                    subscription.callback(message)
                    ran += 1
        return ran

    def _open(self) -> Any:
        held = self._held
        held.enter_context(self._context.handle)  # rcl must not free what it waits on
        held.enter_context(self._guard.handle)
        for subscription in self._subscriptions:
            held.enter_context(subscription.handle)
        wait_set = _rclpy.WaitSet(len(self._subscriptions), 1, 0, 0, 0, 0, self._context.handle)
        held.callback(wait_set.destroy_when_not_in_use)
        held.enter_context(wait_set)  # (its __enter__ returns None)
        self._wait_set = wait_set
        return wait_set

    def close(self) -> None:
        """Free the wait set and release the handles it held; a later `wait` makes a new one."""
        self._wait_set = None
        self._held.close()

    def poll(self, latest: Optional[int] = None) -> int:
        """Run the callbacks of the messages already received, without waiting; how many ran.

        With `latest`, a topic runs only its `latest` newest waiting messages: those before them
        are taken and dropped, counted in `dropped` (a flood costs a take each, not a
        callback; at most MAX_TAKES a topic a call).
        """
        ran = 0
        for subscription in self._subscriptions:
            if latest is None:
                while (message := self._take(subscription)) is not None:
                    subscription.callback(message)
                    ran += 1
                continue
            waiting: collections.deque = collections.deque(maxlen=latest)
            taken = 0
            while taken < MAX_TAKES and (message := self._take(subscription)) is not None:
                waiting.append(message)
                taken += 1
            self.dropped += taken - len(waiting)
            for message in waiting:
                subscription.callback(message)
                ran += 1
        return ran

    @staticmethod
    def _take(subscription: Subscription) -> Any:
        """One waiting message of `subscription` (as its callback takes it), or None."""
        with subscription.handle:
            taken = subscription.handle.take_message(subscription.msg_type, subscription.raw)
        return None if taken is None else taken[0]


class WaitingCommandQueue(CommandQueue[T]):
    """A `CommandQueue` filled by callbacks that the waiting (loop) thread runs itself.

    The condition is released while the thread waits on the subscriptions, so another thread
    (the Foxglove server's) can put an answer; such a put wakes the wait.
    """

    def __init__(self, waiter: SubscriptionWaiter) -> None:
        super().__init__()
        self._waiter = waiter
        self._waiting_thread: Optional[int] = None

    def put(self, item: T) -> None:
        """Append an answer; from a thread other than the waiting one, end its wait."""
        super().put(item)
        if threading.get_ident() != self._waiting_thread:
            self._waiter.wake()

    def _block(self, timeout: float) -> None:
        """Wait on the subscriptions, running the callbacks of what arrives."""
        self._waiting_thread = threading.get_ident()
        self.condition.release()  # held once, by wait() or idle()
        try:
            self._waiter.wait(timeout)
        finally:
            self.condition.acquire()
            self._waiting_thread = None

    def wake(self) -> None:
        """Wake a waiting loop (a request or a stop arrived)."""
        self._waiter.wake()
