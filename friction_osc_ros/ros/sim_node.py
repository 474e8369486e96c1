"""sim_node: the friction oscillator as a real-time ROS 2 plant (node `friction_oscillator`).

The node wires objects that each have one job: `SettingsIntake` (the parameters),
`CommandIntake` (the command topics), `PlantOutputs` (publishers, recorder, Foxglove, from the
topic table `wire.topics`), `SteppingCore` (the engine and its steps), `Health` (counters and
/diagnostics) and a loop (`loops`: realtime, lockstep or scenario) run by its own thread on a
steady clock; the executor thread receives commands, parameters and service calls and hands them
over. Services: ~/reset (Trigger), ~/pause (SetBool), ~/step (Trigger). The interface table is
in the docs (generated from `wire.topics`). No physics here: `friction_osc_ros.dynamics`.
"""
import math
import threading
from typing import Any, Optional

from rclpy.node import Node
from std_srvs.srv import SetBool, Trigger

from ..scenario import load_realism, Realism, ScenarioError, ScenarioPlant
from ..wire import topics
from . import parameters
from .commands import CommandIntake
from .health import Health
from .loops import (
    Housekeeping,
    LOCKSTEP_PIECES,
    LockstepLoop,
    other_clock,
    PlantLoop,
    RealtimeLoop,
    ScenarioLoop,
)
from .outputs import default_bag_path, PlantOutputs
from .pacing import LoopWindow, RequestQueue
from .realtime import parse_cores, RealtimeSetup
from .recorder import McapRecorder, plant_metadata
from .settings import SettingsIntake, StartupError
from .stepping import SteppingCore

#: How long a service call waits for the loop thread [s].
REQUEST_TIMEOUT = 5.0

__all__ = ['FrictionOscillatorNode', 'main', 'StartupError']


class FrictionOscillatorNode(Node):
    """The plant: a thin adapter from ROS interfaces to a steppable engine."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('friction_oscillator', **kwargs)
        self._settings = settings = SettingsIntake(self)
        s, scenario = settings.current, settings.scenario
        lockstep = s.time_mode == 'lockstep'
        realism = self._load_realism(s.realism) if s.realism and scenario is None else None
        physics = parameters.physics(parameters.settings_values(s))
        answered = scenario is not None and scenario.controller_timing == 'realtime'
        active = topics.active(lockstep=lockstep, bristles=physics.law_traits.bristles,
                               actuator=realism is not None or scenario is not None,
                               reference=scenario is not None and scenario.has_reference,
                               timed=not lockstep or answered, answered=answered)
        self._running = True
        self._realtime = RealtimeSetup(s.thread_priority, parse_cores(s.cpu_affinity),
                                       s.lock_memory, s.gc_policy, self.get_logger(),
                                       s.helper_priority, s.gil_switch_interval)
        self._realtime.keep_others_off()  # before the recorder's and the loop's threads start
        self._health = health = Health(self.get_logger(), self.get_fully_qualified_name(),
                                       lambda: self.count_publishers('/clock'))
        origin_ns = 0 if lockstep else self.get_clock().now().nanoseconds
        self._window = LoopWindow()  # a paced loop's sleeps: when the recorder may write
        recorder = McapRecorder(s.record_path or default_bag_path(), plant_metadata(
            s, origin_ns=origin_ns, node=self.get_fully_qualified_name(), realism=realism,
            scenario=scenario), self._window) if s.record else None
        self._outputs = outputs = PlantOutputs(self, active, s.joint_name, recorder)
        outputs.origin_ns = origin_ns
        core: Optional[SteppingCore] = None  # received commands are stamped from it
        self._commands = commands = CommandIntake(
            self, lambda: settings.current, outputs, health,
            stamp=lambda: core.state_stamp_ns() if core is not None else origin_ns,
            now=lambda: core.engine.t if core is not None else 0.0, lockstep=lockstep)
        plant = None if scenario is None else ScenarioPlant(
            scenario, scenario.seed if s.seed < 0 else s.seed)
        self._core = core = SteppingCore(settings, commands, outputs, health, self.get_logger(),
                                         realism, lockstep, plant)
        self.create_service(Trigger, '~/reset', self._srv_reset)
        self.create_service(SetBool, '~/pause', self._srv_pause)
        self.create_service(Trigger, '~/step', self._srv_step)
        self._requests = RequestQueue(commands.answers.wake)
        if s.foxglove_port:
            outputs.foxglove = self._open_foxglove(s)
        args = (core, commands, self._requests, Housekeeping(core, outputs, health), health,
                settings, lambda: self._running, outputs, self._realtime, self._window)
        self._plant_loop: PlantLoop = (
            ScenarioLoop(*args, scenario=scenario, logger=self.get_logger())
            if scenario is not None
            else LockstepLoop(*args) if lockstep else RealtimeLoop(*args))
        self._loop = threading.Thread(target=self._run, name='plant-loop', daemon=True)
        #: Triggered when the loop ends (done or fatal): the runner's executor wakes to see it.
        self._loop_ended = self.create_guard_condition(lambda: None)
        what = (f'scenario {scenario.name!r} ({scenario.controller_timing} controller timing)'
                if scenario is not None else f'{s.time_mode} plant')
        self.get_logger().info(
            f'{what}, {s.engine} engine, {s.friction_law} friction'
            + (f', {s.rate:g} Hz' if not lockstep else f', step {s.step_size:g} s')
            + (f', recording to {recorder.path}' if recorder else '')
            + (f', Foxglove on ws://{s.foxglove_address}:{outputs.foxglove.port}'
               if outputs.foxglove else ''))
        self._loop.start()

    # ------------------------------------------------------------------ what the runner reads
    @property
    def fatal(self) -> Optional[str]:
        """A reason the node must exit (found by the loop thread), or None."""
        return self._plant_loop.fatal

    @property
    def done(self) -> bool:
        """True once a scenario has played to its end (the runner then exits 0)."""
        return self._plant_loop.done

    @property
    def halted(self) -> Optional[str]:
        """Why the plant stopped advancing (the engine failed), or None."""
        return self._core.halted

    @property
    def stats(self) -> dict[str, int]:
        """Steps and command counters (as in /diagnostics)."""
        return self._health.stats

    # ------------------------------------------------------------------ start-up
    def _load_realism(self, path: str) -> Realism:
        """The realism file's sensors and actuator."""
        try:
            return load_realism(path)
        except ScenarioError as error:
            raise StartupError(f'parameter `realism`: {error}') from None

    def _open_foxglove(self, s: parameters.Settings) -> Any:
        """The Foxglove WebSocket server (foxglove_bridge.py), or a StartupError."""
        from .foxglove_bridge import FoxgloveBridge
        name, outputs = self.get_fully_qualified_name(), self._outputs
        try:
            return FoxgloveBridge(
                self, s.foxglove_address, s.foxglove_port,
                [(outputs.names[t], t.type) for t in outputs.publishers],
                {f'{name}/reset': (Trigger, self._srv_reset),
                 f'{name}/pause': (SetBool, self._srv_pause),
                 f'{name}/step': (Trigger, self._srv_step)},
                {outputs.names[topics.BASE_VELOCITY]: self._commands.on_base_velocity,
                 outputs.names[topics.FORCE_COMMAND]: self._commands.on_force})
        except RuntimeError as error:
            raise StartupError(f'parameter `foxglove_port`: {error}') from None

    # ------------------------------------------------------------------ services
    def _scenario_refusal(self, service: str) -> Optional[str]:
        """Why `service` is refused in scenario mode (None outside it).

        A scenario is judged as one run from t = 0 on its own timing: a reset, a pause or a
        step taken by hand would change what the verdicts judge.
        """
        scenario = self._settings.scenario
        if scenario is None:
            return None
        return (f'{service} is refused in scenario mode: the scenario {scenario.name!r} is '
                'played once from t = 0 on its own timing and judged as a whole (restart '
                'sim_node to run it again)')

    def _srv_reset(self, request: Trigger.Request, response: Trigger.Response) -> Any:
        refusal = self._scenario_refusal('~/reset')
        if refusal is not None:
            response.success, response.message = False, refusal
            return response

        def action() -> tuple[bool, str]:
            self._core.reset(self._outputs.origin_ns if self._core.lockstep
                             else self.get_clock().now().nanoseconds)
            return True, 'reset to the initial state at t = 0'

        response.success, response.message = self._requests.submit(action, REQUEST_TIMEOUT)
        return response

    def _srv_pause(self, request: SetBool.Request, response: SetBool.Response) -> Any:
        refusal = self._scenario_refusal('~/pause')
        if refusal is not None:
            response.success, response.message = False, refusal
            return response

        def action() -> tuple[bool, str]:
            self._core.paused = bool(request.data)
            self._core.resync()
            return True, 'paused' if self._core.paused else 'running'

        response.success, response.message = self._requests.submit(action, REQUEST_TIMEOUT)
        return response

    def _srv_step(self, request: Trigger.Request, response: Trigger.Response) -> Any:
        core = self._core
        refusal = self._scenario_refusal('~/step')
        if refusal is not None:
            response.success, response.message = False, refusal
            return response

        def action() -> tuple[bool, str]:
            if not core.paused:
                return False, 'not paused: ~/step advances a paused plant (see ~/pause)'
            if core.halted:
                return False, f'halted: {core.halted} (call ~/reset)'
            if core.lockstep:
                while not core.step_lockstep(LOCKSTEP_PIECES) and not core.halted:
                    pass  # a step over the loop's work budget: finish it here
            else:
                core.step_by(self._settings.current.step_size)
            if core.halted:
                return False, f'halted: {core.halted} (call ~/reset)'
            return True, f't = {core.engine.t:.9f} s'

        response.success, response.message = self._requests.submit(action, REQUEST_TIMEOUT)
        return response

    # ------------------------------------------------------------------ the loop thread
    def _run(self) -> None:
        loop = self._plant_loop
        try:
            self._realtime.enter_loop_thread()
            self._health.realtime = self._realtime.in_effect
            s = self._settings.current
            if self._core.lockstep and s.clock_check_timeout > 0:
                reason = other_clock(self, s.clock_check_timeout, lambda: self._running)
                if reason is not None:
                    self.get_logger().fatal(reason)
                    loop.fatal = reason
                    return
            loop.run()
        except Exception as error:  # the loop must never die silently
            if not self._running or not self.context.ok():
                return  # shutting down (SIGINT/SIGTERM): publishers are already gone
            self.get_logger().fatal(f'plant loop stopped: {error!r}')
            loop.fatal = f'plant loop stopped: {error!r}'
        finally:
            self._window.release()
            if self._commands.waiter is not None:
                self._commands.waiter.close()  # before the node's subscriptions are destroyed
            if self._running:  # (not when shutting down: the runner is not waiting then)
                self._loop_ended.trigger()

    def shutdown(self) -> None:
        """Stop the loop and finalise the recording (everything published is in it)."""
        self._running = False
        self._commands.answers.wake()
        if self._loop.is_alive():
            self._loop.join(timeout=2.0)
        text = self._outputs.close(self._run_metadata())  # a loop that did not stop in time
        # publishes no more
        if text is None:
            return
        if self.context.ok():
            self.get_logger().info(text)
        else:  # after a signal the logger's rosout publisher is gone
            print(f'[friction_oscillator] {text}', flush=True)


    def _run_metadata(self) -> dict[str, dict[str, str]]:
        """The log's records known only at the end: the steps' timing, the answers' age."""
        records: dict[str, dict[str, str]] = {}
        lateness, scenario = self._health.lateness, self._settings.scenario
        if lateness is not None and len(lateness):
            period = (scenario.step_size if scenario is not None
                      else 1.0 / self._settings.current.rate)
            records['friction_osc_ros_timing'] = {
                key: f'{value:.9g}' for key, value in lateness.summary(
                    recent=False, bound=period).items()}
        records['friction_osc_ros_commands'] = {
            key: str(self._health.stats[key]) for key in (
                'rejected_commands', 'lost_commands', 'dropped_commands')}
        wall = getattr(self._plant_loop, 'wall_time', math.nan)
        if math.isfinite(wall):
            records['friction_osc_ros_run'] = {'wall_time_s': f'{wall:.9g}'}
        answers = getattr(self._plant_loop, 'answers', None)
        if answers is not None and len(answers.ages):
            records['friction_osc_ros_answers'] = {
                key: f'{value:.9g}' for key, value in answers.summary().items()}
        return records


def main(args: Optional[list[str]] = None) -> None:
    """Entry point of `ros2 run friction_osc_ros sim_node`."""
    from .runner import spin
    spin(FrictionOscillatorNode, args, 'sim_node', fatal=(StartupError, ValueError, OSError))


if __name__ == '__main__':
    main()
