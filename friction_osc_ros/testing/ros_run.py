"""Running a scenario against a ROS 2 controller: the plant and the controller as processes.

The plant (sim_node with `scenario:=`) plays the scenario in lockstep on an isolated ROS domain
and records everything; the controller is any command (any language) started with
`use_sim_time`, in its own process group. The verdicts come from the recorded log, so they are
the same assessments as `run_scenario`'s.
"""
import fcntl
import math
import os
import random
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from typing import Any, Optional

import numpy as np
import yaml

from ..dynamics import Trajectory
from ..logs import channels, held_at, load_log, LogError, read_series
from ..scenario import (
    answers_summary,
    default_guard,
    INCOMPLETE,
    judge,
    not_evaluated,
    reference_signals,
    Scenario,
    ScenarioResult,
    transitions,
)
from ..wire.topics import ACTUATOR_COMMAND, ACTUATOR_FORCE, ANSWER_AGE, role, TIMING
from ..yamlfile import read_yaml
from .processes import stop_group
from .watchdog import GUARD_CUT


def signals_from_log(path: str, scenario: Scenario) -> tuple[dict[str, np.ndarray], Trajectory]:
    """The run's signals on the step grid, from a scenario-mode recording."""
    truth = load_log(path, ground_truth=True)
    # the states are on the step grid: their times are k h, as the in-process run computes them
    t = np.rint(truth.t / scenario.step_size) * scenario.step_size
    signals = {'t': t, 'x': truth.x, 'v': truth.v, 'friction': truth.friction,
               'stick': truth.stick}
    ns = np.round(t * 1e9).astype(np.int64)

    def held(times: np.ndarray, values: np.ndarray) -> np.ndarray:
        return held_at(times, values, ns)

    try:
        measured = load_log(path)
        m_ns = np.round(measured.t * 1e9).astype(np.int64)
        signals['x_measured'] = held(m_ns, measured.x)
        signals['v_measured'] = held(m_ns, measured.v)
    except LogError:
        signals['x_measured'] = signals['v_measured'] = np.full(len(t), np.nan)
    for name, topic in (('force_command', ACTUATOR_COMMAND), ('force_applied', ACTUATOR_FORCE)):
        times, values = read_series(path, topic.resolved())
        signals[name] = held(times, values)
    signals['base_velocity'] = truth.belt_speed()
    signals.update(reference_signals(scenario, t, truth.x, truth.v))
    signals['bristle'] = truth.bristle if truth.bristle is not None else np.full(len(t), np.nan)
    names = channels(path, [])
    for key, row in (('lateness', TIMING), ('answer_age', ANSWER_AGE)):
        found = [name for name in names if role(name) is row]
        if found:  # a realtime run: step k's value, stamped with its grid time (step 0: none)
            times, values = read_series(path, found[0])
            series = np.full(len(t), np.nan)
            index = np.searchsorted(ns, times)
            inside = (index < len(ns)) & (ns[np.minimum(index, len(ns) - 1)] == times)
            series[index[inside]] = values[inside]
            signals[key] = series
    log = Trajectory(t, truth.x, truth.v, truth.friction, truth.stick, transitions(signals),
                     scenario.params, truth.metadata, truth.warnings, truth.bristle,
                     truth.base_velocity)
    return signals, log


def run_ros_scenario(scenario: Scenario, command: str, seed: Optional[int] = None,
                     log_path: Optional[str] = None, domain: Optional[int] = None,
                     guard: Optional[float] = None, verbose: bool = True,
                     command_wait_timeout: Optional[float] = None) -> ScenarioResult:
    """Run `scenario` against the ROS 2 controller started by `command` (a shell-like string).

    The ROS domain is `domain`, else ROS_DOMAIN_ID from the environment, else a free one in
    0-101 held for the run. `command_wait_timeout` [s of wall time] overrides the scenario's.

    Returns a `ScenarioResult` whose `exit_code` is 0/1 (verdicts), or 3 when the controller
    crashed or did not answer, the plant failed, or the wall-clock `guard` [s] ran out; the
    partial log is kept at `log_path` (a temporary file if None).
    """
    guard = default_guard(scenario) if guard is None else guard
    lock = None
    if domain is None and os.environ.get('ROS_DOMAIN_ID', '').strip():
        domain = int(os.environ['ROS_DOMAIN_ID'])  # the user's choice
    elif domain is None:
        domain, lock = free_domain()
    try:
        return _run(scenario, command, seed, log_path, domain, guard, verbose,
                    command_wait_timeout)
    finally:
        if lock is not None:
            lock.close()


#: The ROS domains a run may pick (ROS documents 0-101 as safe on Linux), and where it marks
#: the one it holds.
DOMAINS = range(0, 102)
_LOCKS = os.path.join(tempfile.gettempdir(), 'friction_osc_ros_domains')


def free_domain() -> tuple[int, Any]:
    """A ROS domain no other run of this machine holds, and its lock (close it to release).

    Two concurrent runs never share one.
    """
    os.makedirs(_LOCKS, exist_ok=True)
    for domain in random.Random().sample(list(DOMAINS), len(DOMAINS)):
        lock = open(os.path.join(_LOCKS, f'{domain}.lock'), 'w')
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            lock.close()
            continue
        return domain, lock
    raise ValueError(f'every ROS domain in {DOMAINS.start}-{DOMAINS.stop - 1} is held by '
                     'another run: set ROS_DOMAIN_ID')


def _tail(path: str, lines: int = 12) -> str:
    """The last `lines` lines of a text file ('' if it cannot be read)."""
    try:
        with open(path, errors='replace') as f:
            return ''.join(f.readlines()[-lines:]).rstrip()
    except OSError:
        return ''


def _exit_text(code: int) -> str:
    """'code 1', or 'signal SIGSEGV' for a process a signal ended."""
    if code < 0:
        try:
            return f'signal {signal.Signals(-code).name}'
        except ValueError:
            return f'signal {-code}'
    return f'code {code}'


def _portable(scenario: Scenario, path: str) -> str:
    """The path of the scenario's file, written to `path` if it has none.

    Written: a dict's scenario, or a file's with keys set by `--set` or a campaign.
    """
    if os.path.isfile(scenario.path) and read_yaml(scenario.path)[0] == scenario.source:
        return os.path.abspath(scenario.path)
    with open(path, 'w', encoding='utf-8') as f:
        yaml.safe_dump(scenario.portable_source(), f, sort_keys=False)
    return path


def _run(scenario: Scenario, command: str, seed: Optional[int], log_path: Optional[str],
         domain: int, guard: float, verbose: bool,
         command_wait_timeout: Optional[float]) -> ScenarioResult:
    temporary = log_path is None  # removed after the run: the user asked for no log
    if log_path is None:
        log_path = os.path.join(tempfile.mkdtemp(prefix='friction_osc_test_'), 'run.mcap')
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1')
    if verbose:
        print(f'friction_osc_test: ROS_DOMAIN_ID {domain}, wall-clock guard {guard:g} s, '
              f'log {log_path}', flush=True)
    logs_dir = os.path.dirname(os.path.abspath(log_path))
    os.makedirs(logs_dir, exist_ok=True)
    # each run's files are named after its log: two runs in one folder keep theirs
    stem = os.path.splitext(os.path.abspath(log_path))[0]
    names = f'{stem}.params.yaml'  # (a command line is any text: YAML-quoted in a file)
    with open(names, 'w', encoding='utf-8') as f:
        yaml.safe_dump({'/**': {'ros__parameters': {'controller_name': f'{command} (ROS 2)'}}},
                       f)
    plant_cmd = [sys.executable, '-m', 'friction_osc_ros.ros.sim_node', '--ros-args',
                 '--params-file', names,
                 '-p', f'scenario:={_portable(scenario, f"{stem}.scenario.yaml")}',
                 '-p', 'record:=true',
                 '-p', f'record_path:={log_path}', '-p', 'clock_check_timeout:=0.0']
    if seed is not None:
        plant_cmd += ['-p', f'seed:={seed}']
    if command_wait_timeout is not None:
        plant_cmd += ['-p', f'command_wait_timeout:={command_wait_timeout!r}']
    controller_cmd = shlex.split(command) + ['--ros-args', '-p', 'use_sim_time:=true']
    controller_log, plant_log = f'{stem}.controller.log', f'{stem}.plant.log'
    plant_out = open(plant_log, 'w')
    controller_out = open(controller_log, 'w')
    message = ''
    start = time.monotonic()
    plant = subprocess.Popen(plant_cmd, env=env, stdout=plant_out, stderr=subprocess.STDOUT,
                             start_new_session=True)
    try:
        controller = subprocess.Popen(controller_cmd, env=env, stdout=controller_out,
                                      stderr=subprocess.STDOUT, start_new_session=True)
    except OSError as error:
        stop_group(plant)
        plant_out.close()
        controller_out.close()
        raise ValueError(f'--controller {command!r}: {error.strerror}') from None
    try:
        while plant.poll() is None:
            if controller.poll() is not None:
                message = f'the controller exited with {_exit_text(controller.returncode)}'
                break
            if time.monotonic() - start > guard:
                message = f'{GUARD_CUT} {guard:g} s ran out'
                break
            time.sleep(0.05)
    finally:
        plant_code = stop_group(plant)
        stop_group(controller)
        plant_out.close()
        controller_out.close()
    if not message and plant_code != 0:
        with open(plant_log) as f:
            lines = [line.strip() for line in f if line.startswith('sim_node:')]
        message = lines[-1].removeprefix('sim_node: ') if lines else \
            f'the plant exited with code {plant_code}'
    seed = scenario.seed if seed is None else seed
    result = result_from_log(log_path, scenario, seed, message, controller_log,
                             controller=f'{command} (ROS 2, domain {domain})',
                             wall_time=time.monotonic() - start, kept=not temporary)
    if temporary:
        shutil.rmtree(logs_dir, ignore_errors=True)
        result.log_path = None
    return result


def result_from_log(log_path: str, scenario: Scenario, seed: int, message: str = '',
                    controller_log: str = '', controller: str = '',
                    wall_time: float = math.nan, kept: bool = True) -> ScenarioResult:
    """The verdicts of a run from its log (a ROS run's, or any scenario log to compare).

    `message` says what ended the run early ('' if nothing did); `kept` False: the run's
    folder is removed after this (the message quotes the controller's output, not its path).
    """
    try:
        signals, log = signals_from_log(log_path, scenario)
    except LogError as error:
        empty = np.empty(0)
        signals = {name: empty for name in ('t', 'x', 'v', 'friction', 'force_command',
                                            'force_applied', 'x_measured', 'v_measured',
                                            'base_velocity', 'bristle', 'reference',
                                            'reference_velocity', 'error', 'velocity_error')}
        signals['stick'] = np.empty(0, dtype=bool)
        log = Trajectory(empty, empty, empty, empty, signals['stick'], [], scenario.params)
        message = message or f'no usable log: {error}'
    simulated = float(signals['t'][-1]) if len(signals['t']) else 0.0
    if message.startswith('the controller exited') and controller_log:
        tail = _tail(controller_log)
        message += (f' at t = {simulated:.6g} s simulated (of {scenario.duration:g} s)'
                    + (f'; its log: {controller_log}' if kept else '')
                    + (f'; its last output:\n{tail}' if tail else ''))
    complete = not message and len(signals['t']) and math.isclose(
        float(signals['t'][-1]), scenario.duration, abs_tol=scenario.step_size / 2)
    if not message and not complete:
        message = (f'the run ended before the scenario did, at t = {simulated:.6g} s of '
                   f'{scenario.duration:g} s')
    if complete:
        results, code = judge(signals, log, scenario)
    else:
        results = [not_evaluated(a, message) for a in scenario.assessments]
        code = INCOMPLETE
    ages = signals.get('answer_age')
    answers = None if ages is None else answers_summary(ages[~np.isnan(ages)])
    return ScenarioResult(scenario, seed, results, log, signals, code, message, log_path,
                          controller=controller, wall_time=wall_time, answers=answers)
