"""Real-time options and deadline accounting: cores, priorities, locked memory, the GC policy,
every step's lateness in the diagnostics, the log and its metadata."""
import gc
import os
from types import SimpleNamespace

from mcap.reader import make_reader
import numpy as np
import pytest

from friction_osc_ros.ros.pacing import LatenessLog, RealtimePacer
from friction_osc_ros.ros.realtime import parse_cores, RealtimeSetup


def test_cores_parse_and_refuse_what_the_machine_lacks():
    assert parse_cores('') == ()
    assert parse_cores('0') == (0,)
    available = sorted(os.sched_getaffinity(0))
    assert parse_cores(f'{available[0]}-{available[-1]}') == tuple(available)
    for bad in ('x', '3-1', '-1', str(max(available) + 100)):
        with pytest.raises(ValueError):
            parse_cores(bad)


def test_cores_as_controller_manager_takes_them_and_absurd_ranges_cost_nothing():
    import array
    import time
    first = min(os.sched_getaffinity(0))
    for given in (first, [first], (first,), array.array('q', [first]), str(first)):
        assert parse_cores(given) == (first,), given
    started = time.perf_counter()
    with pytest.raises(ValueError, match='4000000000 is not one'):
        parse_cores('0-4000000000')  # never expanded: 1e7 cores would take 1.2 GB
    assert time.perf_counter() - started < 1.0
    for bad in ([True], ['1'], 2.5, {'a': 1}):
        with pytest.raises(ValueError, match='integer array'):
            parse_cores(bad)


@pytest.mark.ros
def test_the_node_takes_an_integer_array_of_cores(launch, probe):
    from rosprobe import Plant
    core = max(os.sched_getaffinity(0))
    node = launch(args=('--ros-args', '-p', f'cpu_affinity:=[{core}]'), rate=200.0)
    plant = Plant(probe)
    plant.wait_ready(timeout=60.0)
    assert node.stop() == 0, node.output()
    assert 'invalid literal' not in node.output()


def test_the_lateness_log_summarises_the_window_and_the_run():
    log = LatenessLog(window=100)
    for k in range(1000):
        log.add(1e-3 if k < 900 else 1e-5)  # late steps first, then on time
    recent, whole = log.summary(), log.summary(recent=False, bound=5e-4)
    assert recent['lateness_max_ms'] == pytest.approx(0.01) and recent['steps'] == 100
    assert whole['lateness_max_ms'] == pytest.approx(1.0) and whole['steps'] == 1000
    assert whole['late_fraction'] == pytest.approx(0.9)
    assert whole['lateness_p50_ms'] == pytest.approx(1.0)


def test_the_pacer_measures_how_late_a_tick_starts():
    now = [0.0]
    pacer = RealtimePacer(0.001, clock=lambda: now[0],
                          sleep=lambda s: now.__setitem__(0, now[0] + s + 2e-4))
    pacer.wait()
    assert pacer.lateness == pytest.approx(2e-4)  # the sleep overshot by 0.2 ms
    assert pacer.slack() == pytest.approx(0.0008)


def test_options_without_the_privilege_say_so_and_run_on(monkeypatch):
    lines = []
    logger = SimpleNamespace(warning=lines.append)

    def refuse(*args):
        raise PermissionError(1, 'Operation not permitted')

    monkeypatch.setattr(os, 'sched_setscheduler', refuse)
    setup = RealtimeSetup(80, (), False, 'default', logger)
    setup.enter_loop_thread()
    assert setup.in_effect['scheduling'] == 'SCHED_OTHER'
    assert len(lines) == 1 and 'thread_priority' in lines[0] and 'CAP_SYS_NICE' in lines[0]


def test_helper_threads_without_the_privilege_say_so_once(monkeypatch):
    import sys
    import threading
    lines = []
    calls = []

    def refuse(tid, policy, param):
        calls.append(tid)
        raise PermissionError(1, 'Operation not permitted')

    monkeypatch.setattr(os, 'sched_setscheduler', refuse)
    interval = sys.getswitchinterval()
    stop = threading.Event()
    other = threading.Thread(target=stop.wait)
    other.start()
    try:
        setup = RealtimeSetup(0, (), False, 'default', SimpleNamespace(warning=lines.append),
                              helper_priority=70, switch_interval=2e-4)
        setup.enter_loop_thread()
        assert calls and threading.get_native_id() not in calls  # the others, not the loop
        assert setup.in_effect['helper_scheduling'] == 'SCHED_OTHER'
        assert len(lines) == 1 and 'helper_priority' in lines[0]
        assert sys.getswitchinterval() == pytest.approx(2e-4)
        assert setup.in_effect['gil_switch_interval_ms'] == '0.2'
    finally:
        sys.setswitchinterval(interval)
        stop.set()
        other.join()


def test_the_helper_priority_must_be_below_the_loops():
    from friction_osc_ros.ros import parameters
    values = parameters.settings_values(parameters.Settings())
    assert parameters.check({**values, 'thread_priority': 80, 'helper_priority': 70}) is None
    reason = parameters.check({**values, 'thread_priority': 80, 'helper_priority': 80})
    assert reason is not None and '`helper_priority`' in reason
    assert parameters.check({**values, 'helper_priority': 10}) is not None  # no loop priority


def test_the_deadline_gc_policy_freezes_and_collects_with_slack():
    setup = RealtimeSetup(0, (), False, 'deadline', SimpleNamespace(warning=print))
    try:
        setup.enter_loop_thread()
        assert not gc.isenabled() and gc.get_freeze_count() > 0
        for _ in range(500):  # young cyclic garbage: only a collection frees it
            cycle: list = []
            cycle.append(cycle)
        before = gc.get_count()[0]
        assert before > 100
        setup.collect_if(slack=0.0001, period=0.001)  # no slack: nothing
        assert gc.get_count()[0] >= before
        setup.collect_if(slack=0.0009, period=0.001)
        assert gc.get_count()[0] < before
    finally:
        gc.enable()
        gc.unfreeze()


@pytest.mark.ros
@pytest.mark.skipif(os.geteuid() != 0, reason='SCHED_FIFO and mlockall need root here')
def test_a_realtime_plant_with_the_options_accounts_for_every_step(launch, probe, tmp_path):
    from rosprobe import Plant

    from friction_osc_ros.logs import step_lateness
    cores = sorted(os.sched_getaffinity(0))
    path = tmp_path / 'rt.mcap'
    node = launch(rate=500.0, thread_priority=50, cpu_affinity=str(cores[-1]),
                  lock_memory=True, gc_policy='deadline', record=True, record_path=str(path),
                  helper_priority=40, gil_switch_interval=2e-4)
    plant = Plant(probe)
    plant.wait_ready(timeout=60.0)  # a loaded machine takes seconds to start a plant
    loop = 'friction_oscillator: loop'
    assert plant.wait(lambda: plant.diagnostic(loop, 'lateness_p99_ms') is not None, 60.0)
    # A count, not a time: at least a second of steps seen before the plant is stopped.
    assert plant.wait(lambda: len(plant.states) > 500, 60.0), len(plant.states)
    assert plant.diagnostic(loop, 'scheduling') == 'SCHED_FIFO 50'
    assert plant.diagnostic(loop, 'loop_cores') == str(cores[-1])
    assert plant.diagnostic(loop, 'memory_locked') == 'yes'
    assert plant.diagnostic(loop, 'gc_policy').startswith('deadline')
    assert plant.diagnostic(loop, 'helper_scheduling') == 'SCHED_FIFO 40'
    assert plant.diagnostic(loop, 'gil_switch_interval_ms') == '0.2'
    policies = {}  # every thread of the plant: the loop at 50, all the others at 40
    for tid in os.listdir(f'/proc/{node.proc.pid}/task'):
        with open(f'/proc/{node.proc.pid}/task/{tid}/stat') as f:
            fields = f.read().rsplit(')', 1)[1].split()
        policies[tid] = (int(fields[38]), int(fields[37]))  # (policy, rt_priority)
    assert sorted(set(policies.values())) == [(1, 40), (1, 50)], policies
    if len(cores) > 1:  # the loop alone on its core, Fast DDS's threads (started first) too
        placement = {tid: os.sched_getaffinity(int(tid)) for tid in policies}
        assert all((cores[-1] in placement[tid]) == (policies[tid] == (1, 50))
                   for tid in policies), placement
    assert float(plant.diagnostic(loop, 'lateness_p50_ms')) >= 0.0
    assert node.stop() == 0, node.output()
    lateness = step_lateness(str(path))
    assert len(lateness) > 100 and (lateness >= 0).all()
    counts, _ = np.histogram(lateness, bins=[0, 1e-4, 1e-3, 1e-2, 1.0])
    assert counts.sum() == len(lateness)
    with open(path, 'rb') as f:
        records = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    timing = records['friction_osc_ros_timing']
    assert int(float(timing['steps'])) == len(lateness)
    assert float(timing['lateness_max_ms']) == pytest.approx(lateness.max() * 1e3, rel=1e-6)
