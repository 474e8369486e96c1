"""Controller testing end to end: plant + demo_controller in lockstep, from the recorded state."""
from conftest import wait_for
import pytest

from friction_osc_ros.logs import load_log

pytestmark = pytest.mark.ros


def run_closed_loop(launch, tmp_path, name, enabled, steps=9000):
    path = tmp_path / f'{name}.mcap'
    plant = launch(time_mode='lockstep', wait_for_command=True, command_wait_timeout=10.0,
                   record=True, record_path=str(path))
    controller = launch('friction_osc_ros.ros.demo_controller', use_sim_time=True,
                        enabled=enabled, damping=0.8)

    def done():
        try:
            import shutil
            shutil.copy(path, str(path) + '.peek')
            return load_log(str(path) + '.peek').t[-1] >= steps * 1e-3
        except Exception:
            return False

    assert wait_for(done, 180.0, period=0.5), plant.output() + controller.output()
    assert plant.stop() == 0
    controller.stop()
    return load_log(str(path))


def test_demo_controller_suppresses_stick_slip(launch, tmp_path):
    open_loop = run_closed_loop(launch, tmp_path, 'open', enabled=False)
    closed = run_closed_loop(launch, tmp_path, 'closed', enabled=True)
    t_open, t_closed = open_loop.t, closed.t
    window_open = t_open > 6.0
    window_closed = t_closed > 6.0
    # Without control: steady stick-slip (the limit cycle sticks 0.8 s of every 7.1 s).
    assert open_loop.stick[window_open].mean() > 0.08
    assert sum(e.kind == 'stick' for e in open_loop.events) >= 2
    # With velocity feedback: one breakaway, then steady sliding without any stick.
    assert not closed.stick[window_closed].any()
    assert sum(e.kind == 'stick' for e in closed.events if e.t > 6.0) == 0
    amplitude_open = open_loop.x[window_open].max() - open_loop.x[window_open].min()
    amplitude_closed = closed.x[window_closed].max() - closed.x[window_closed].min()
    assert amplitude_closed < 0.2 * amplitude_open


def test_demo_controller_answers_and_follows_its_parameters(launch, probe):
    """Each state gets -damping x'; set at run time (EventsExecutor serves the services)."""
    import math

    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    from rosprobe import Plant
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    from friction_osc_ros.ros.qos import topic_qos
    controller = launch('friction_osc_ros.ros.demo_controller', damping=0.5)
    answers: list[float] = []
    probe.create_subscription(Float64, 'force_command', lambda m: answers.append(m.data),
                              topic_qos())
    states = probe.create_publisher(JointState, 'joint_states', topic_qos())
    plant = Plant(probe)  # its helpers: wait, call
    assert plant.wait(lambda: states.get_subscription_count() > 0, 20.0)

    def expect_answer(velocity: float, expected: float) -> None:
        """Fail unless the controller answers states of `velocity` with `expected`.

        States are sent until that answer arrives: the first ones may precede the match of
        the answer's reader, and answers to the states of the step before may still be on
        their way (each step's expected answer differs from the one before).
        """
        before = len(answers)
        for _ in range(50):
            states.publish(JointState(name=['mass'], position=[0.0], velocity=[velocity],
                                      effort=[0.0]))
            if plant.wait(lambda: expected in answers[before:], 0.2):
                return
        raise AssertionError(f'no answer {expected} to {velocity} (got {answers[before:]}): '
                             + controller.output())

    expect_answer(2.0, -1.0)
    expect_answer(math.nan, 0.0)  # a non-finite velocity gets no force
    states.publish(b'\x00\x01\x00\x00\x05')  # no JointState: ignored, not a crash
    expect_answer(-4.0, 2.0)
    for name, value in (('damping', ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                   double_value=0.25)),
                        ('enabled', ParameterValue(type=ParameterType.PARAMETER_BOOL,
                                                   bool_value=True))):
        result = plant.call(SetParameters, '/demo_controller/set_parameters',
                            SetParameters.Request(parameters=[Parameter(name=name,
                                                                        value=value)]))
        assert result.results[0].successful
    expect_answer(2.0, -0.5)
    disable = Parameter(name='enabled', value=ParameterValue(type=ParameterType.PARAMETER_BOOL,
                                                             bool_value=False))
    result = plant.call(SetParameters, '/demo_controller/set_parameters',
                        SetParameters.Request(parameters=[disable]))
    assert result.results[0].successful
    expect_answer(2.0, 0.0)
    refused = Parameter(name='damping', value=ParameterValue(
        type=ParameterType.PARAMETER_DOUBLE, double_value=-1.0))
    result = plant.call(SetParameters, '/demo_controller/set_parameters',
                        SetParameters.Request(parameters=[refused]))
    assert not result.results[0].successful  # out of its range
    assert controller.stop() == 0  # SIGINT: a clean exit
