"""What users and disks do to the plant: full disks, stalls, signals, bad start-ups, pauses."""
import os
import signal
import subprocess
import sys
import time

from conftest import NodeProcess, REPO, wait_for
import pytest
from rosprobe import Plant, stamp
from std_srvs.srv import SetBool, Trigger

from friction_osc_ros.logs import load_log

pytestmark = pytest.mark.ros

LOOP = 'friction_oscillator: loop'


def latest(plant, name=LOOP):
    for array in reversed(plant.diagnostics):
        for status in array.status:
            if status.name == name:
                return status
    return None


def level(plant, name=LOOP):
    status = latest(plant, name)
    if status is None:
        return None
    return status.level[0] if isinstance(status.level, bytes) else status.level


@pytest.fixture
def small_disk(tmp_path):
    mount = tmp_path / 'disk'
    mount.mkdir()
    if subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=256k', 'tmpfs', str(mount)],
                      capture_output=True).returncode != 0:
        pytest.skip('cannot mount a tmpfs here (needs root)')
    yield mount
    subprocess.run(['umount', '-l', str(mount)], capture_output=True)


def test_disk_full_stops_recording_not_the_plant(launch, probe, small_disk):
    path = small_disk / 'run.mcap'
    node = launch(time_mode='lockstep', record=True, record_path=str(path))
    plant = Plant(probe)
    plant.wait_ready()
    assert plant.wait(lambda: plant.diagnostic(LOOP, 'record_error') not in (None, ''), 60.0)
    assert 'No space left' in plant.diagnostic(LOOP, 'record_error')
    assert level(plant) == 2  # ERROR
    assert plant.wait(lambda: int(plant.diagnostic(LOOP, 'record_dropped')) > 0, 10.0)
    count = len(plant.states)
    plant.spin_for(1.0)
    assert len(plant.states) > count  # the plant keeps running
    assert node.stop() == 0, node.output()
    out = node.output()
    assert out.count('recording stopped') >= 1 and 'Traceback' not in out
    log = load_log(str(path))  # what was written before the disk filled up stays readable
    assert len(log.t) > 100


def test_parameters_the_engine_cannot_resolve_are_rejected_and_services_answer(launch, probe):
    from rcl_interfaces.msg import Parameter
    from rcl_interfaces.srv import SetParametersAtomically
    from rosprobe import _value
    launch(rate=500.0)
    plant = Plant(probe)
    plant.wait_ready()
    request = SetParametersAtomically.Request(parameters=[
        Parameter(name='mass', value=_value(1e-6)),
        Parameter(name='stiffness', value=_value(1e9))])
    result = plant.call(SetParametersAtomically, '/friction_oscillator/set_parameters_atomically',
                        request).result
    assert not result.successful and 'period' in result.reason
    assert not plant.set_parameter('stiffness', 1e9).successful
    plant.states.clear()
    plant.spin_for(1.0)
    assert len(plant.states) > 300  # never froze
    assert plant.call(Trigger, '/friction_oscillator/reset', Trigger.Request()).success


def test_reset_and_resume_in_realtime_refuse_no_step(launch, probe):
    launch(rate=500.0)
    plant = Plant(probe)
    plant.wait_ready()
    for _ in range(3):
        assert plant.call(Trigger, '/friction_oscillator/reset', Trigger.Request()).success
        assert plant.call(SetBool, '/friction_oscillator/pause',
                          SetBool.Request(data=True)).success
        assert plant.call(SetBool, '/friction_oscillator/pause',
                          SetBool.Request(data=False)).success
    diagnostics = len(plant.diagnostics)
    assert plant.wait(lambda: len(plant.diagnostics) > diagnostics + 1, 10.0)
    assert plant.diagnostic(LOOP, 'engine_errors') == '0'
    assert 'refused' not in latest(plant).message  # (overruns may come from the noisy machine)


def test_a_stall_warns_and_the_status_returns_to_ok(launch, probe):
    # 50 Hz: an overrun is a tick later than a whole period (20 ms), which this noisy machine
    # does not produce by itself; the 0.5 s stop does.
    node = launch(rate=50.0)
    plant = Plant(probe)
    plant.wait_ready()
    os.killpg(node.proc.pid, signal.SIGSTOP)  # a VM stall of 0.5 s
    time.sleep(0.5)
    os.killpg(node.proc.pid, signal.SIGCONT)
    assert plant.wait(lambda: level(plant) == 1, 10.0)
    assert int(plant.diagnostic(LOOP, 'overruns')) >= 1
    assert plant.wait(lambda: level(plant) == 0, 15.0)  # judged on a recent window
    assert int(plant.diagnostic(LOOP, 'overruns')) >= 1  # the total stays a value


def test_sighup_finalises_the_recording(launch, probe, tmp_path):
    from mcap.reader import make_reader
    path = tmp_path / 'hup.mcap'
    node = launch(time_mode='lockstep', record=True, record_path=str(path))
    Plant(probe).wait_ready()
    node.signal(signal.SIGHUP)
    assert node.proc.wait(10) == 0
    with open(path, 'rb') as f:
        summary = make_reader(f).get_summary()  # finalised: a summary, an index
    assert summary is not None and summary.chunk_indexes
    assert load_log(str(path)).warnings == []


def _interpreter_start_up() -> float:
    """Wall time for the interpreter to start (site and .pth files) before any of our code [s].

    A signal in that window is CPython's to handle (no program code runs yet), so the delays
    below count from its end.
    """
    times = []
    for _ in range(3):
        start = time.monotonic()
        subprocess.run([sys.executable, '-c', 'pass'], check=True)
        times.append(time.monotonic() - start)
    return sorted(times)[1]


@pytest.mark.parametrize('delay', [0.05, 0.3, 0.8])
def test_a_signal_during_start_up_exits_quietly(delay):
    executable = os.path.join(os.path.dirname(sys.executable), 'sim_node')
    start_up = _interpreter_start_up()
    proc = subprocess.Popen([executable], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, cwd=REPO, start_new_session=True)
    time.sleep(start_up + delay)
    proc.send_signal(signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=20)
    except subprocess.TimeoutExpired:  # it ignored the signal: never leave it running
        os.killpg(proc.pid, signal.SIGKILL)
        out, _ = proc.communicate()
        raise AssertionError(f'still running 20 s after SIGINT:\n{out}') from None
    assert 'Traceback' not in out and 'KeyboardInterrupt' not in out, out
    assert proc.returncode == 0, out


def test_a_misspelt_parameter_in_a_params_file_is_refused(tmp_path):
    params = tmp_path / 'p.yaml'
    params.write_text('friction_oscillator:\n  ros__parameters:\n    mu_kinetik: 0.5\n')
    result = subprocess.run([sys.executable, '-m', 'friction_osc_ros.ros.sim_node',
                             '--ros-args', '--params-file', str(params)], capture_output=True,
                            text=True, timeout=30, cwd=REPO)
    out = (result.stdout + result.stderr).strip()
    assert result.returncode == 1 and 'did you mean `mu_kinetic`' in out, out


@pytest.mark.parametrize('args, needle', [
    (['-p', 'time_mode:=lokstep'], '`time_mode`'),
    (['-p', 'engine:=rk4'], '`engine`'),
    (['-p', 'mass:=-1.0'], '`mass`'),
    (['-p', 'mass:=heavy'], '`mass`'),
    (['-p', 'joint_name:='], '`joint_name`'),
    (['-p', 'stiffness:=1e9'], 'period'),
    (['-p', 'base_velocity:=50.0'], '`base_velocity`'),
    (['-p', 'wait_for_command:=true'], '`wait_for_command` needs `time_mode` lockstep'),
    (['-p', 'masss:=2.0'], '`masss` is not a sim_node parameter (did you mean `mass`?)'),
    (['-p', 'mass:=2.0', '-p', 'stifness:=2.0'], 'did you mean `stiffness`'),
    (['--params-file', '/nonexistent.yaml'], 'nonexistent'),
    (['--params-file', os.path.join(REPO, 'README.md')], 'README'),
])
def test_bad_start_up_values_give_one_line_and_exit_1(args, needle):
    result = subprocess.run([sys.executable, '-m', 'friction_osc_ros.ros.sim_node',
                             '--ros-args', *args], capture_output=True, text=True, timeout=30,
                            cwd=REPO)
    out = (result.stdout + result.stderr).strip()
    assert result.returncode == 1, out
    assert len(out.splitlines()) == 1 and needle in out, out
    if 'engine' in needle:
        assert 'method' not in out


def test_diagnostics_are_absolute_and_named_after_the_node(launch, probe):
    launch(time_mode='lockstep', args=('--ros-args', '-r', '__ns:=/rig3'))
    from diagnostic_msgs.msg import DiagnosticArray

    from friction_osc_ros.ros.qos import topic_qos
    arrays = []
    probe.create_subscription(DiagnosticArray, '/diagnostics', arrays.append, topic_qos())
    assert wait_for(lambda: arrays, 20.0, spin=probe.spin)
    names = {s.name for s in arrays[-1].status}
    assert 'rig3/friction_oscillator: loop' in names, names


def test_paused_plant_keeps_publishing_its_state_and_clock(launch, probe):
    from rosgraph_msgs.msg import Clock

    from friction_osc_ros.ros.qos import clock_qos
    launch(time_mode='lockstep', start_paused=True)
    plant = Plant(probe)
    clocks = []
    probe.create_subscription(Clock, '/clock', clocks.append, clock_qos())
    plant.wait_ready()  # the first heartbeat (after the lockstep start-up check)
    plant.states.clear()
    clocks.clear()
    plant.spin_for(2.5)
    assert len(plant.states) >= 10 and len(clocks) >= 10  # ~10 Hz heartbeats
    assert {stamp(m) for m in plant.states} == {0.0}  # the unchanged state
    assert len(plant.diagnostics) >= 1


def test_a_second_lockstep_clock_is_refused(launch, probe, tmp_path):
    # The first plant is past its own start-up check once it publishes.
    first = launch(time_mode='lockstep', start_paused=True)
    Plant(probe).wait_ready()
    second = NodeProcess('friction_osc_ros.ros.sim_node',
                         {'time_mode': 'lockstep', 'clock_check_timeout': 3.5},
                         ('--ros-args', '-r', '__ns:=/other'), tmp_path / 'second.log')
    try:
        assert second.proc.wait(30) == 1, second.output()
        assert 'another node publishes /clock' in second.output(), second.output()
    finally:
        second.stop()
    assert first.proc.poll() is None


def test_lockstep_stamps_lie_on_the_step_grid(launch, probe):
    launch(time_mode='lockstep', step_size=0.0003)
    plant = Plant(probe)
    plant.wait_ready()
    plant.wait(lambda: len(plant.states) > 3000, 30.0)
    for m in plant.states[:3000]:
        ns = m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
        assert ns % 300_000 == 0


#: A real chattering case of the switch engine (found by fuzzing 4.7k random valid parameter
#: sets with random commands: about 0.2 % chatter, with x1' = x2 in stick as with eq. 19): the
#: applied force slides along the static limit inside the band, and the engine cannot advance.
CHATTERING = dict(mass=0.039165818451218554, stiffness=210.7323168171371,
                  normal_force=0.0060790697363328925, mu_static=1.7037547471303327,
                  mu_kinetic=1.4205605710816296, friction_law='exponential',
                  decay=0.5344310778172822, stick_band=0.04591433777801894,
                  base_velocity=-0.022543338684661407, drive_amplitude=0.010811879327928854,
                  drive_frequency=16.554075704219088)
CHATTERING_FORCE = -0.010358279645805647


def test_an_engine_failure_halts_with_a_reason_and_reset_recovers(launch, probe):
    from std_msgs.msg import Float64
    launch(time_mode='lockstep', engine='switch', command_timeout=0.0, start_paused=True,
           **CHATTERING)
    plant = Plant(probe)
    plant.wait_ready()
    plant.force.publish(Float64(data=CHATTERING_FORCE))
    plant.spin_for(0.3)
    assert plant.call(SetBool, '/friction_oscillator/pause', SetBool.Request(data=False)).success
    assert plant.wait(lambda: plant.diagnostic(LOOP, 'halted') not in (None, ''), 20.0)
    assert 'chattering' in plant.diagnostic(LOOP, 'halted') and level(plant) == 2
    plant.spin_for(0.5)  # the states published before the halt may trail the diagnostics
    held = stamp(plant.states[-1])
    plant.states.clear()
    plant.spin_for(1.0)
    assert len(plant.states) >= 5 and {stamp(m) for m in plant.states} == {held}  # heartbeats
    steps = plant.diagnostic(LOOP, 'steps')
    plant.spin_for(1.2)
    assert plant.diagnostic(LOOP, 'steps') == steps  # not retried
    result = plant.call(Trigger, '/friction_oscillator/step', Trigger.Request())
    assert not result.success
    plant.states.clear()
    assert plant.call(Trigger, '/friction_oscillator/reset', Trigger.Request()).success
    # It runs again from t = 0 (these parameters chatter again at 13.5 ms, even unforced).
    assert plant.wait(lambda: any(0.0 < stamp(m) < held for m in plant.states), 10.0)


def test_a_stop_signal_lost_in_an_import_still_stops_the_executable():
    """A KeyboardInterrupt raised in a weakref callback is dropped ("Exception ignored"):
    the signal the entry point recorded still ends the run, with 0."""
    script = ('import signal, rclpy\n'
              'from friction_osc_ros import startup\n'
              'from friction_osc_ros.ros.runner import spin\n'
              'startup.stop_signal = signal.SIGINT\n'
              "spin(lambda: rclpy.create_node('lost_signal_probe'), [], 'probe')\n"
              "print('stopped')\n")
    result = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                            timeout=60, cwd=REPO)
    assert result.returncode == 0 and 'stopped' in result.stdout, result.stdout + result.stderr


def test_a_stop_signal_wakes_an_idle_executor_at_once():
    """The executor of an idle node waits in rcl for SPIN_PERIOD (its idle passes would hold the
    GIL at random instants of the plant's deadlines); a stop signal still ends it at once."""
    script = ('import rclpy\n'
              'from friction_osc_ros.ros import runner\n'
              'runner.SPIN_PERIOD = 600.0\n'  # nothing but the signal can end the wait
              "runner.spin(lambda: rclpy.create_node('idle_probe'), [], 'probe')\n"
              "print('stopped', flush=True)\n")
    proc = subprocess.Popen([sys.executable, '-c', script], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, cwd=REPO)
    try:
        time.sleep(3.0 + _interpreter_start_up())  # rclpy up and spinning
        sent = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=30)
        took = time.monotonic() - sent
    finally:
        proc.kill()
    assert proc.returncode == 0 and 'stopped' in out, out
    assert took < 10.0, f'{took:.2f} s: the signal did not wake the executor'


def test_force_commands_in_big_endian_cdr_apply_and_bytes_that_are_no_float64_are_rejected(
        launch, probe, tmp_path):
    """The plant takes force_command raw: little-endian CDR is decoded by hand, any other
    encoding by rclpy, and bytes that are no Float64 (a raw publisher can send any) answer the
    state, keep the force and are not recorded; the state log is the same as with messages."""
    import math
    import struct

    from rosprobe import answer_each_state

    from friction_osc_ros.logs import read_series

    def force(k):
        return 0.4 * math.sin(0.02 * k)

    def big_endian(f):  # and at step 5 three bytes that are no Float64
        return b'\x00\x01\x00' if f is None else b'\x00\x00\x00\x00' + struct.pack('>d', f)

    def run(name, raw):
        path = tmp_path / f'{name}.mcap'
        node = launch(time_mode='lockstep', wait_for_command=True, command_wait_timeout=10.0,
                      record=True, record_path=str(path))
        plant = Plant(probe)
        if raw:
            done, sub = answer_each_state(plant, lambda k: None if k == 5 else force(k),
                                          wrap=big_endian)
        else:  # messages; at step 5 the force of step 4 (what a rejected answer keeps)
            done, sub = answer_each_state(plant, lambda k: force(4) if k == 5 else force(k))
        assert plant.wait(lambda: len(done) >= 300, 120.0)
        rejected = plant.diagnostic(LOOP, 'rejected_commands')
        if raw:
            assert plant.wait(lambda: plant.diagnostic(LOOP, 'rejected_commands') == '1', 10.0)
        probe.destroy_subscription(sub)
        assert node.stop() == 0, node.output()
        log = load_log(str(path))
        _, commands = read_series(str(path), '/force_command')
        return list(zip(log.t, log.x, log.v, strict=True))[:250], commands[:250], rejected, node

    states, commands, rejected, _ = run('messages', False)
    raw_states, raw_commands, _, node = run('raw', True)
    assert rejected in (None, '0')
    assert raw_states == states
    assert commands[5] == force(4) and raw_commands[5] == force(6)  # not recorded: no gap
    assert 'not a std_msgs/Float64' in node.output()
