"""sim_node over real DDS: a probe node in this process, the plant in a subprocess."""
import math
import signal

import numpy as np
import pytest
from rosprobe import answer_each_state, Plant, stamp
from std_msgs.msg import Float64
from std_srvs.srv import SetBool, Trigger

from friction_osc_ros.dynamics import closed_form, OscillatorParams

pytestmark = pytest.mark.ros


def test_joint_states_at_rate_with_monotonic_stamps(launch, probe):
    launch(rate=200.0, joint_name='slider')
    plant = Plant(probe)
    plant.wait_ready()
    plant.states.clear()
    assert plant.wait(lambda: len(plant.states) >= 400, 30.0)
    # The rate in the stamps (realtime: simulated time follows the steady clock): a loaded
    # machine may drop a tick now and then, the median interval stays the period.
    stamps = [stamp(m) for m in plant.states]
    assert np.all(np.diff(stamps) > 0)
    assert float(np.median(np.diff(stamps))) == pytest.approx(1 / 200, rel=0.1)
    for m in plant.states:
        assert m.name == ['slider'] and len(m.position) == len(m.velocity) == len(m.effort) == 1
        assert all(math.isfinite(v) for v in (*m.position, *m.velocity, *m.effort))


def test_base_velocity_step_and_force_command_with_timeout(launch, probe):
    launch(base_velocity=0.0, command_timeout=0.3, rate=500.0)
    plant = Plant(probe)
    plant.wait_ready()
    # Fixed base, mass at rest and stuck: a force below the static limit (1 N) is balanced.
    plant.force.publish(Float64(data=0.5))
    assert plant.wait(lambda: abs(plant.states[-1].effort[0] + 0.5) < 1e-9, 5.0)
    assert plant.sticks[-1]
    # ... and released after command_timeout (0.3 s of simulated time).
    assert plant.wait(lambda: abs(plant.states[-1].effort[0]) < 1e-9, 5.0)
    # A belt speed step: the stuck mass rides the belt at the new speed.
    plant.base_velocity.publish(Float64(data=0.3))
    # (switch model, the default engine: within the stick band vbar = 1e-4 m/s)
    assert plant.wait(lambda: abs(plant.states[-1].velocity[0] - 0.3) <= 1e-4, 5.0)


@pytest.mark.parametrize('mode', ['lockstep', 'realtime'])
def test_steady_stick_slip_matches_closed_form(launch, probe, mode):
    p = OscillatorParams(mu_static=1.0, mu_kinetic=0.8, base_velocity=0.5)
    extra = {'real_time_factor': 20.0} if mode == 'realtime' else {}
    launch(engine='event', time_mode=mode, **extra)
    plant = Plant(probe)
    plant.wait_ready()
    assert plant.wait(lambda: sum(e.name == ['stick'] for e in plant.events) >= 6, 60.0)
    times = [(e.name[0], stamp(e)) for e in plant.events]
    if mode == 'realtime':
        times = [(k, t - stamp(plant.states[0])) for k, t in times]
    pairs = [(a[1], b[1]) for a, b in zip(times, times[1:], strict=False)
             if a[0] == 'stick' and b[0] == 'slip']
    sticks = [t for k, t in times if k == 'stick']
    tol = 1e-6 if mode == 'lockstep' else 1e-3  # realtime: within the 1 ms sampling period
    assert pairs[-1][1] - pairs[-1][0] == pytest.approx(closed_form.steady_stick_duration(p),
                                                         abs=tol)
    assert sticks[-1] - sticks[-2] == pytest.approx(closed_form.steady_period(p, 0, 0), abs=tol)


def test_parameters_valid_invalid_and_read_only(launch, probe):
    launch(time_mode='lockstep')
    plant = Plant(probe)
    plant.wait_ready()
    assert plant.set_parameter('mu_kinetic', 0.6).successful
    assert plant.get_parameter('mu_kinetic') == 0.6
    for name, value, reason in [('mu_kinetic', 1.5, 'mu_kinetic'), ('mass', -1.0, 'mass'),
                                ('mass', math.nan, 'mass'),
                                ('mass', 'heavy', 'wrong parameter type'),
                                ('friction_law', 'stribek', 'friction_law'),
                                ('engine', 'event', 'read-only'),
                                ('stick_band', math.inf, 'stick_band')]:
        result = plant.set_parameter(name, value)
        assert not result.successful, (name, value)
        assert reason.lower() in result.reason.lower(), result.reason
    assert plant.get_parameter('mass') == 1.0
    count = len(plant.states)
    assert plant.wait(lambda: len(plant.states) > count + 100, 10.0)  # still running


def test_pause_step_and_reset(launch, probe):
    launch(time_mode='lockstep', start_paused=True, step_size=0.002)
    plant = Plant(probe)
    plant.wait_ready()  # a paused plant republishes its state (heartbeats, 10 Hz)
    assert plant.wait(lambda: len(plant.states) >= 5, 10.0)  # heartbeats: nothing advances
    assert {stamp(m) for m in plant.states} == {0.0}
    for _ in range(5):
        assert plant.call(Trigger, '/friction_oscillator/step', Trigger.Request()).success
    assert plant.wait(lambda: stamp(plant.states[-1]) == pytest.approx(0.010, abs=1e-12), 5.0)
    assert plant.call(SetBool, '/friction_oscillator/pause', SetBool.Request(data=False)).success
    assert plant.wait(lambda: stamp(plant.states[-1]) > 1.0, 20.0)
    assert not plant.call(Trigger, '/friction_oscillator/step', Trigger.Request()).success
    assert plant.call(SetBool, '/friction_oscillator/pause', SetBool.Request(data=True)).success
    assert plant.call(Trigger, '/friction_oscillator/reset', Trigger.Request()).success
    # The probe drains up to its queue depth (1000 states of the free run) first: 0.7-0.8 s
    # here, seconds on a loaded machine.
    assert plant.wait(lambda: stamp(plant.states[-1]) == 0.0
                      and plant.states[-1].position[0] == 0.0, 30.0)


def scripted_run(launch, steps=1500):
    """Lockstep plant waiting for each command; a fresh probe answers state k with u(k)."""
    from conftest import close, make_probe
    probe = make_probe()  # its own: the previous run's answering subscription must not answer
    try:
        node = launch(time_mode='lockstep', wait_for_command=True, command_wait_timeout=5.0)
        plant = Plant(probe)
        answer_each_state(plant, lambda k: 0.6 * math.sin(0.01 * k))
        assert plant.wait(lambda: len(plant.states) >= steps, 120.0)
        node.stop()
    finally:
        close(probe)
    # Keyed by stamp: state 0 is published before discovery completes and may be missed.
    return {stamp(m): (m.position[0], m.velocity[0], m.effort[0]) for m in plant.states}


def test_lockstep_is_deterministic(launch, rclpy_context):
    first = scripted_run(launch)
    second = scripted_run(launch)
    common = sorted(set(first) & set(second))
    assert len(common) >= 1499
    assert [first[t] for t in common] == [second[t] for t in common]


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_signals_end_the_node_cleanly(launch, probe, sig):
    node = launch()
    plant = Plant(probe)
    plant.wait_ready()
    node.signal(sig)
    assert node.proc.wait(10) == 0, node.output()


def test_bad_commands_are_rejected_and_floods_do_not_stall(launch, probe):
    launch(rate=500.0, max_force=100.0)
    plant = Plant(probe)
    plant.wait_ready()
    for value in (math.nan, math.inf, -math.inf, 1e12):
        plant.force.publish(Float64(data=value))
        plant.base_velocity.publish(Float64(data=value))
    # (before the flood: under one, a tick runs only the newest commands of each topic)
    assert plant.wait(lambda: plant.diagnostic('friction_oscillator: loop',
                                               'rejected_commands') == '8', 10.0)
    plant.states.clear()
    for _ in range(1000):  # 10 000 valid commands in bursts (~10 kHz)
        for _ in range(10):
            plant.force.publish(Float64(data=0.1))
        plant.probe.spin(0.0005)
    # The loop went on stepping through the flood: states keep coming, a second of them.
    assert plant.wait(lambda: len(plant.states) > 1 and
                      stamp(plant.states[-1]) - stamp(plant.states[0]) > 1.0, 20.0)
    assert all(math.isfinite(m.position[0]) and math.isfinite(m.velocity[0])
               for m in plant.states)


def test_a_flood_from_two_publishers_keeps_the_realtime_loop_on_time(launch, probe, tmp_path):
    """Two 10 kHz floods: the loop runs the newest commands, drops and counts the rest."""
    import subprocess
    import sys

    from mcap.reader import make_reader

    from friction_osc_ros.logs import read_metadata  # noqa: F401  (the log's records below)
    path = tmp_path / 'flood.mcap'
    node = launch(rate=1000.0, record=True, record_path=str(path))
    plant = Plant(probe)
    plant.wait_ready(timeout=60.0)
    flood = ('import rclpy, time; from std_msgs.msg import Float64; rclpy.init(); '
             "n = rclpy.create_node('flood'); p = n.create_publisher(Float64, '{topic}', 1000); "
             'end = time.monotonic() + 4.0\n'
             'while time.monotonic() < end:\n'
             '    [p.publish(Float64(data=0.1)) for _ in range(10)]; time.sleep(0.001)')
    floods = [subprocess.Popen([sys.executable, '-c', flood.format(topic=topic)])
              for topic in ('force_command', 'base_velocity')]
    try:
        for f in floods:
            f.wait(60)
    finally:
        for f in floods:
            f.kill()
    loop = 'friction_oscillator: loop'
    assert plant.wait(lambda: int(plant.diagnostic(loop, 'dropped_commands') or 0) > 0, 10.0)
    plant.states.clear()
    assert plant.wait(lambda: len(plant.states) > 200, 20.0)  # it goes on stepping
    assert node.stop() == 0, node.output()
    with open(path, 'rb') as f:
        records = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    assert int(records['friction_osc_ros_commands']['dropped_commands']) > 0


def test_live_cycle_analytics_match_the_closed_forms(launch, probe):
    p = OscillatorParams(mu_static=1.0, mu_kinetic=0.8, base_velocity=0.5)
    launch(engine='event', time_mode='lockstep')
    plant = Plant(probe)
    plant.wait_ready()
    status = 'friction_oscillator: cycle analytics'
    assert plant.wait(lambda: plant.diagnostic(status, 'periodic') == '1', 60.0)

    def value(key):
        return float(plant.diagnostic(status, key))

    assert value('stick_duration') == pytest.approx(closed_form.steady_stick_duration(p),
                                                    rel=1e-6)
    assert value('period') == pytest.approx(closed_form.steady_period(p, 0, 0), rel=1e-6)
    assert value('closed_form_period') == pytest.approx(closed_form.steady_period(p, 0, 0))
    # x_max and the energy come from 1 ms samples: within the sampling error.
    assert value('x_max') == pytest.approx(value('closed_form_x_max'), rel=1e-5)
    assert value('dissipated_energy') == pytest.approx(value('closed_form_dissipated_energy'),
                                                       rel=1e-3)
    assert plant.diagnostic(status, 'critical_base_velocity_eq14') is not None
    assert plant.diagnostic('friction_oscillator: loop', 'steps') is not None
