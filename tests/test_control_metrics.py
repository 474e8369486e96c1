"""Control metrics against hand-computed values, references in scenarios, controllers that see
the reference and the belt speed; assessments that fail for the right reason."""
import math

import numpy as np
import pytest

from friction_osc_ros.scenario import metrics, Scenario, ScenarioError
from friction_osc_ros.scenario.metrics import Step
from friction_osc_ros.testing import run_scenario

T = np.round(np.arange(0.0, 4.0 + 1e-9, 0.01), 10)


def _response() -> np.ndarray:
    """0 until 1.003 s (off the grid: no ties), a ramp of 2/s to a peak of 1.2, held to 2 s,
    then 1."""
    y = np.clip((T - 1.003) * 2.0, 0.0, 1.2)
    y[T >= 2.0] = 1.0
    return y


def test_step_metrics_by_hand():
    y, step = _response(), Step(1.0, 0.0, 1.0, 4.0)
    assert metrics.overshoot(T, y, step) == pytest.approx(20.0)
    assert metrics.rise_time(T, y, step) == pytest.approx(0.40)  # 10 % at 1.06 s, 90 % 1.46
    assert metrics.settling_time(T, y, step, 0.05) == pytest.approx(1.0)  # from 2.0 s
    assert metrics.settling_time(T, y, step, 0.25) == pytest.approx(0.38)  # y >= 0.75: 1.38
    down = Step(1.0, 1.0, 0.0, 4.0)  # the mirror image: the same figures
    assert metrics.overshoot(T, 1.0 - y, down) == pytest.approx(20.0)
    assert metrics.rise_time(T, 1.0 - y, down) == pytest.approx(0.40)


def test_step_metrics_fail_as_their_names_say():
    stuck = np.where(T >= 1.0, 0.5, 0.0)  # halfway, and stays there
    step = Step(1.0, 0.0, 1.0, 4.0)
    assert math.isnan(metrics.overshoot(T, stuck, step))  # did not reach: no good response
    assert metrics.rise_time(T, stuck, step) == math.inf  # never reaches 90 %
    assert metrics.settling_time(T, stuck, step, 0.05) == math.inf  # outside at the end
    assert math.isnan(metrics.overshoot(T, stuck, Step(5.0, 0.0, 1.0, 6.0)))  # empty window


def test_error_integrals_and_effort_by_hand():
    e = np.where((T >= 1.0) & (T <= 3.0), 2.0, 0.0)
    window = (T >= 1.0) & (T <= 3.0)
    assert metrics.iae(T[window], e[window], 1.0) == pytest.approx(4.0)
    assert metrics.ise(T[window], e[window], 1.0) == pytest.approx(8.0)
    assert metrics.itae(T[window], e[window], 1.0) == pytest.approx(4.0)  # int_0^2 2 tau
    assert metrics.mean_abs(T, np.full(len(T), -0.006), 1.0) == pytest.approx(0.006)
    ramp = T.copy()
    # the one window rule: t >= after (the sample at t = after is in)
    assert metrics.rms(T, ramp, 3.0) == pytest.approx(np.sqrt(np.mean(T[T >= 3.0] ** 2)))
    assert metrics.max_abs(T, -ramp, 1.0) == pytest.approx(4.0)
    assert metrics.energy(T, np.full(len(T), 3.0), 2.0) == pytest.approx(18.0)
    u = np.array([0.0, 1.0, 0.0, 2.0])
    assert metrics.total_variation(np.arange(4.0), u, 0.0) == pytest.approx(4.0)


def test_stick_count_and_time():
    stick = np.zeros(len(T), dtype=bool)
    stick[(T >= 0.5) & (T < 1.0)] = True
    stick[(T >= 2.0) & (T < 2.25)] = True
    assert metrics.stick_count(T, stick, 0.0, 4.0) == 2
    assert metrics.stick_count(T, stick, 1.5, 4.0) == 1
    assert metrics.stick_time(T, stick, 0.0, 4.0, 0.01) == pytest.approx(0.75)


REFERENCE_SCENARIO = {
    'name': 'reference_steps', 'plant': {'preset': 'moving_base_coulomb',
                                         'params': {'base_velocity': 0.0}},
    'duration': 8.0, 'step_size': 0.001,
    'inputs': {'reference_position': [{'at': 0.0, 'value': 0.0}, {'at': 1.0, 'value': 0.3}]},
    'assessments': [
        {'kind': 'overshoot', 'signal': 'x', 'below': 20.0},
        {'kind': 'rise_time', 'signal': 'x', 'below': 1.0},
        {'kind': 'settling_time', 'signal': 'x', 'tolerance': 0.03, 'below': 5.0},
        {'kind': 'steady_state_error', 'signal': 'x', 'after': 6.0, 'below': 0.03},
        {'kind': 'tracking_error', 'signal': 'x', 'after': 6.0, 'below': 0.03, 'measure': 'max'},
        {'kind': 'limit_cycle_amplitude', 'signal': 'x', 'after': 6.0, 'below': 0.03},
        {'kind': 'control_effort', 'after': 0.0, 'below': 1e3},
        {'kind': 'iae', 'signal': 'x', 'after': 0.0, 'below': 10.0}]}


def _pid(kp=40.0, ki=30.0, kd=12.0, period=0.001):
    """A PID on the scenario's reference (through `obs`), with friction compensation."""
    state = {'integral': 0.0}

    def control(t, x, v, obs):
        if not math.isfinite(obs.reference_position):
            return 0.0
        error = obs.reference_position - x
        state['integral'] += error * period
        return kp * error + ki * state['integral'] - kd * v

    return control


def test_a_controller_tracks_the_scenario_reference_it_sees(tmp_path):
    scenario = Scenario.from_dict(REFERENCE_SCENARIO, str(tmp_path / 's.yaml'))
    assert scenario.has_reference and len(scenario.reference_position.steps(8.0)) == 1
    result = run_scenario(scenario, controller=_pid())
    assert result.exit_code == 0, [(a.name, a.value, a.message) for a in result.assessments]
    sig = result.signals
    assert np.isnan(sig['reference_velocity']).all()
    np.testing.assert_array_equal(sig['error'], sig['reference'] - sig['x'])
    assert sig['reference'][int(0.5 / 0.001)] == 0.0 and sig['reference'][-1] == 0.3


def test_a_mass_stuck_off_target_fails_every_steady_state_check(tmp_path):
    """No control: the mass stays at 0, 0.3 m off target, and has no limit cycle."""
    scenario = Scenario.from_dict(REFERENCE_SCENARIO, str(tmp_path / 's.yaml'))
    result = run_scenario(scenario, controller=lambda t, x, v: 0.0)
    by = {a.kind: a for a in result.assessments}
    assert result.exit_code == 1
    for kind in ('rise_time', 'settling_time', 'steady_state_error', 'tracking_error',
                 'limit_cycle_amplitude'):
        assert by[kind].passed is False, (kind, by[kind].value)
    assert by['steady_state_error'].value == pytest.approx(0.3)
    assert by['rise_time'].value == math.inf


def test_no_assessment_passes_on_a_window_after_the_run(tmp_path):
    """A window that starts after the run's end has no samples: every kind says NaN, none
    passes (no_stick_after once passed with '0 s of stick')."""
    after = 5.0  # the run is 2 s long
    data = dict(REFERENCE_SCENARIO, duration=2.0, assessments=[
        {'kind': 'no_stick_after', 't': after},
        {'kind': 'stick_fraction', 'after': after, 'below': 1.0},
        {'kind': 'stick_count', 'after': after, 'below': 1},
        {'kind': 'stick_time', 'after': after, 'below': 1.0},
        {'kind': 'rms_error', 'signal': 'x', 'reference': 0.0, 'after': after, 'below': 10.0},
        {'kind': 'limit_cycle_amplitude', 'signal': 'x', 'after': after, 'below': 10.0},
        {'kind': 'steady_state_error', 'signal': 'x', 'after': after, 'below': 10.0},
        {'kind': 'tracking_error', 'signal': 'x', 'after': after, 'below': 10.0},
        {'kind': 'iae', 'signal': 'x', 'after': after, 'below': 10.0},
        {'kind': 'ise', 'signal': 'x', 'after': after, 'below': 10.0},
        {'kind': 'itae', 'signal': 'x', 'after': after, 'below': 10.0},
        {'kind': 'control_effort', 'after': after, 'below': 10.0}])
    result = run_scenario(Scenario.from_dict(data, str(tmp_path / 's.yaml')),
                          controller=lambda t, x, v: 0.0)
    assert result.exit_code == 1
    for a in result.assessments:
        assert a.passed is False and math.isnan(a.value), (a.kind, a.value, a.message)


def test_a_four_argument_controller_sees_the_reference_and_the_belt(tmp_path):
    data = dict(REFERENCE_SCENARIO, duration=2.0, assessments=[
        {'kind': 'max_abs', 'signal': 'x', 'limit': 10.0}])
    data['plant'] = {'preset': 'moving_base_coulomb'}  # v0 = 0.5 m/s
    data['inputs'] = dict(data['inputs'], base_velocity=[{'at': 1.5, 'value': 0.2}])
    seen = []
    run_scenario(Scenario.from_dict(data, str(tmp_path / 's.yaml')),
                 controller=lambda t, x, v, obs: seen.append((t, obs)) or 0.0)
    assert seen[0][1].base_velocity == 0.5 and seen[-1][1].base_velocity == 0.2
    assert seen[0][1].reference_position == 0.0 and seen[-1][1].reference_position == 0.3
    assert math.isnan(seen[0][1].reference_velocity)


def test_a_csv_trajectory_as_the_reference(tmp_path):
    (tmp_path / 'traj.csv').write_text('t,position,velocity\n0,0,0.1\n1,0.1,0.1\n2,0.1,0\n')
    data = dict(REFERENCE_SCENARIO, duration=2.0, inputs={
        'reference_position': {'file': 'traj.csv'}}, assessments=[
        {'kind': 'tracking_error', 'signal': 'x', 'after': 0.0, 'below': 1.0}])
    scenario = Scenario.from_dict(data, str(tmp_path / 's.yaml'))
    assert scenario.reference_position.value_at(0.5) == pytest.approx(0.05)
    assert scenario.reference_velocity.value_at(1.5) == pytest.approx(0.05)
    result = run_scenario(scenario, controller=lambda t, x, v: 0.0)
    assert result.signals['reference'][-1] == pytest.approx(0.1)
    overshoot = dict(data, assessments=[{'kind': 'overshoot', 'signal': 'x', 'below': 1.0}])
    judged = run_scenario(Scenario.from_dict(overshoot, str(tmp_path / 's.yaml')))
    assert judged.assessments[0].passed is None and 'no step' in judged.assessments[0].message


@pytest.mark.parametrize(('inputs', 'assessment', 'message'), [
    ({}, {'kind': 'overshoot', 'signal': 'x', 'below': 5.0}, 'needs inputs.reference'),
    ({'reference_position': {'file': 'missing.csv'}},
     {'kind': 'max_abs', 'signal': 'x', 'limit': 1.0}, 'reference_position.file'),
    ({'reference_position': [{'at': 0.0, 'value': 0.1}]},
     {'kind': 'tracking_error', 'signal': 'x', 'after': 0.0, 'below': 1.0, 'measure': 'mean'},
     'measure'),
    ({'reference_position': [{'at': 0.0, 'value': 0.1}]},
     {'kind': 'settling_time', 'signal': 'x', 'below': 1.0}, 'tolerance'),
])
def test_malformed_references_and_assessments_are_refused(tmp_path, inputs, assessment,
                                                          message):
    data = dict(REFERENCE_SCENARIO, inputs=inputs, assessments=[assessment])
    with pytest.raises(ScenarioError, match=message):
        Scenario.from_dict(data, str(tmp_path / 's.yaml'))


def test_the_installed_json_schema_is_the_parsers_and_holds_the_shipped_scenarios():
    import glob
    import json
    import os

    from conftest import REPO
    import jsonschema
    import yaml

    from friction_osc_ros.scenario.schema import json_schema
    with open(os.path.join(REPO, 'config', 'scenario.schema.json')) as f:
        installed = json.load(f)
    assert installed == json.loads(json.dumps(json_schema()))  # (regenerate: python -m ...)
    validator = jsonschema.Draft202012Validator(installed)
    scenarios = sorted(glob.glob(os.path.join(REPO, 'config', 'scenarios', '*.yaml')))
    assert len(scenarios) >= 4
    for path in scenarios:
        with open(path) as f:
            errors = list(validator.iter_errors(yaml.safe_load(f)))
        assert not errors, (path, [e.message for e in errors])
    assert not list(validator.iter_errors(REFERENCE_SCENARIO))


@pytest.mark.parametrize('broken', [
    {'duration': -1.0}, {'duration': 'long'}, {'step_size': 2.0}, {'seed': -3},
    {'unknown_key': 1}, {'plant': {'preset': 'nonesuch'}},
    {'plant': {'params': {'masss': 1.0}}}, {'controller': {'period': 0.0}},
    {'inputs': {'base_velocity': [{'value': 1.0}]}},
    {'inputs': {'base_velocity': [{'at': 0.0, 'value': 1.0, 'sine': {}}]}},
    {'inputs': {'reference_position': {'path': 'x.csv'}}},
    {'assessments': []}, {'assessments': [{'kind': 'nonesuch'}]},
    {'assessments': [{'kind': 'max_abs', 'signal': 'q', 'limit': 1.0}]},
    {'assessments': [{'kind': 'tracking_error', 'signal': 'x', 'after': 0.0, 'below': 1.0,
                      'measure': 'mean'}]},
    {'sensors': {'position': {'noise': {'stddev': 1e-3}}}},
    {'actuator': {'force': {'maximum': 1.0}}},
])
def test_what_the_parser_refuses_the_schema_refuses_too(tmp_path, broken):
    import jsonschema

    from friction_osc_ros.scenario.schema import json_schema
    data = dict(REFERENCE_SCENARIO, **broken)
    with pytest.raises(ScenarioError):
        Scenario.from_dict(data, str(tmp_path / 's.yaml'))
    assert list(jsonschema.Draft202012Validator(json_schema()).iter_errors(data))


def test_a_recorded_reference_is_replayed_from_a_log(tmp_path):
    """A run's log carries its reference: another scenario replays it (inputs.from_log)."""
    first = Scenario.from_dict(dict(REFERENCE_SCENARIO, duration=2.0), str(tmp_path / 'a.yaml'))
    run_scenario(first, controller=lambda t, x, v: 0.0, log_path=str(tmp_path / 'a.mcap'))
    replay = dict(REFERENCE_SCENARIO, duration=2.0, inputs={
        'from_log': {'path': 'a.mcap', 'topics': ['reference']}})
    second = Scenario.from_dict(replay, str(tmp_path / 'b.yaml'))
    assert second.reference_position.value_at(0.5) == 0.0
    assert second.reference_position.value_at(1.5) == 0.3
    assert second.reference_velocity is None  # (the first gave none: NaN recorded)


def test_a_stuck_mass_fails_overshoot_saying_it_did_not_reach(tmp_path):
    import yaml

    from friction_osc_ros.testing import run_scenario, Scenario
    data = {'plant': {'preset': 'moving_base_coulomb', 'params': {'base_velocity': 0.0}},
            'duration': 2.0,
            'inputs': {'reference_position': [{'at': 0.0, 'value': 0.0},
                                              {'at': 0.5, 'value': 0.3}]},
            'assessments': [{'kind': 'overshoot', 'signal': 'x', 'below': 10.0}]}
    (tmp_path / 's.yaml').write_text(yaml.safe_dump(data))
    result = run_scenario(Scenario.load(str(tmp_path / 's.yaml')), lambda t, x, v: 0.0)
    verdict = result.assessments[0]
    assert verdict.passed is False and math.isnan(verdict.value)
    assert 'did not reach 90 % of the step' in verdict.message


def test_a_settling_band_relative_to_each_step(tmp_path):
    import yaml

    from friction_osc_ros.scenario import ScenarioError
    from friction_osc_ros.testing import run_scenario, Scenario
    data = {'plant': {'preset': 'moving_base_coulomb', 'params': {'base_velocity': 0.0}},
            'duration': 4.0,
            'inputs': {'reference_position': [{'at': 0.0, 'value': 0.0},
                                              {'at': 0.5, 'value': 0.2},
                                              {'at': 2.0, 'value': 0.6}]},
            'assessments': [{'kind': 'settling_time', 'signal': 'x', 'tolerance': '2 %',
                             'below': 2.0}]}
    (tmp_path / 's.yaml').write_text(yaml.safe_dump(data))
    s = Scenario.load(str(tmp_path / 's.yaml'))
    assert s.assessments[0].options['tolerance'] == 0.02
    state = {'i': 0.0}

    def pi(t, x, v, obs):
        state['i'] += (obs.reference_position - x) * 0.001
        return 80.0 * (obs.reference_position - x) + 150.0 * state['i'] - 20.0 * v

    result = run_scenario(s, pi)
    t, x = result.signals['t'], result.signals['x']
    steps = s.reference_position.steps(float(t[-1]))
    by_hand = [metrics.settling_time(t, x, step, 0.02 * abs(step.r1 - step.r0))
               for step in steps]  # 4 mm about 0.2 m, then 8 mm about 0.6 m
    assert result.assessments[0].value == max(by_hand)
    for bad in ('2', 'x %', '-1 %', '0 %'):
        data['assessments'][0]['tolerance'] = bad
        (tmp_path / 's.yaml').write_text(yaml.safe_dump(data))
        with pytest.raises(ScenarioError, match="percentage such as '2 %'"):
            Scenario.load(str(tmp_path / 's.yaml'))


# --- planned moves ---------------------------------------------------------------------------

def test_move_metrics_by_hand():
    """A ramp 0 -> 1 over [1, 2] s followed 0.1 s late, overshooting to 1.1 and back by 2.5 s."""
    r = np.clip(T - 1.0, 0.0, 1.0)
    y = np.clip(T - 1.1, 0.0, 1.1)
    y[T >= 2.5] = 1.0
    move = metrics.Move(1.0, 2.0, 0.0, 1.0, 4.0)
    assert metrics.following_error(T, y, r, move) == pytest.approx(0.1)
    assert metrics.settling_time(T, y, move.arrival(), 0.05) == pytest.approx(0.5)  # 2.5 - 2
    assert metrics.settling_time(T, y, move.arrival(), 0.15) == pytest.approx(0.0)
    assert math.isnan(metrics.following_error(T, y, r, metrics.Move(5.0, 6.0, 0, 1, 7.0)))


def test_profiles_and_trajectories_know_their_moves(tmp_path):
    from friction_osc_ros.scenario.inputs import Profile, Segment, Table
    ramps = Profile((Segment(0.0, value=0.1), Segment(1.0, ramp_to=0.5, over=2.0),
                     Segment(2.0, value=0.3), Segment(4.0, ramp_to=0.3, over=1.0),
                     Segment(6.0, ramp_to=0.0, over=1.0)))
    # the first ramp is cut by the step at 2 s (at 0.3); a ramp to where it is is no move
    assert ramps.moves(10.0) == [metrics.Move(1.0, 2.0, 0.1, 0.3, 2.0),
                                 metrics.Move(6.0, 7.0, 0.3, 0.0, 10.0)]
    table = Table(np.array([0.0, 1.0, 2.0, 3.0, 4.0, 5.0]),
                  np.array([0.0, 0.0, 0.2, 0.4, 0.4, 0.1]))
    assert table.moves(9.0) == [metrics.Move(1.0, 3.0, 0.0, 0.4, 4.0),
                                metrics.Move(4.0, 5.0, 0.4, 0.1, 9.0)]


MOVE_SCENARIO = {
    'name': 'planned_move', 'plant': {'preset': 'moving_base_coulomb',
                                      'params': {'base_velocity': 0.0}},
    'duration': 6.0, 'step_size': 0.001,
    'inputs': {'reference_position': [{'at': 0.0, 'value': 0.0},
                                      {'at': 1.0, 'ramp_to': 0.3, 'over': 1.5}]},
    'assessments': [
        {'kind': 'following_error', 'signal': 'x', 'below': 0.1},
        {'kind': 'move_settling_time', 'signal': 'x', 'tolerance': '10 %', 'below': 3.0},
        {'kind': 'overshoot', 'signal': 'x', 'below': 20.0}]}


def test_a_planned_move_is_judged_by_following_error_and_settling_after_it(tmp_path):
    scenario = Scenario.from_dict(MOVE_SCENARIO, str(tmp_path / 's.yaml'))
    tracked = {a.kind: a for a in run_scenario(scenario, controller=_pid()).assessments}
    assert tracked['following_error'].passed, tracked['following_error'].message
    assert tracked['move_settling_time'].passed, tracked['move_settling_time'].message
    assert tracked['move_settling_time'].window == (2.5, 6.0)
    assert tracked['overshoot'].passed is None and 'following_error' in \
        tracked['overshoot'].message  # a ramp has no step: pointed to the move metrics
    stuck = {a.kind: a for a in run_scenario(scenario, controller=lambda t, x, v: 0.0
                                             ).assessments}
    assert stuck['following_error'].passed is False
    assert stuck['following_error'].value == pytest.approx(0.3)  # the whole move, at its end
    assert stuck['move_settling_time'].value == math.inf
    # An independent figure: the max |r - x| of the tracked run's samples within the ramp.
    result = run_scenario(scenario, controller=_pid())
    sig = result.signals
    inside = (sig['t'] >= 1.0) & (sig['t'] <= 2.5)
    by = {a.kind: a for a in result.assessments}
    assert by['following_error'].value == np.max(np.abs(sig['reference'] - sig['x'])[inside])


# --- the shipped controllers: one formula for a number and for a batch ----------------------

def test_the_shipped_controllers_answer_numbers_as_before_and_arrays_per_plant():
    from types import SimpleNamespace

    from friction_osc_ros.testing import controllers
    rng = np.random.default_rng(2)
    n, steps = 7, 50
    xs, vs = rng.normal(0, 0.3, (steps, n)), rng.normal(0, 0.5, (steps, n))
    xs[10, 3] = vs[10, 3] = math.nan  # one plant's bad sample: 0 N for it alone
    obs = [SimpleNamespace(reference_position=rng.normal(0, 0.2, n),
                           reference_velocity=np.where(rng.random(n) < 0.5, math.nan, 0.1),
                           base_velocity=rng.choice([-0.3, 0.0, 0.4], n)) for _ in range(steps)]
    for make in (lambda: controllers.damping(0.7),
                 lambda: controllers.pid(0.2, 30.0, 12.0, 4.0, 0.001),
                 lambda: controllers.pid_coulomb(30.0, 12.0, 4.0, 0.001, coulomb=0.6)):
        assert make().vectorized
        batch, singles = make(), [make() for _ in range(n)]
        four = isinstance(batch, controllers.PIDCoulomb)
        for k in range(steps):
            args = (obs[k],) if four else ()
            forces = batch(k * 0.001, xs[k], vs[k], *args)
            assert forces.shape == (n,)
            if k == 10:
                assert forces[3] == 0.0 and np.isfinite(forces).all()
            for i in range(n):
                one = (SimpleNamespace(**{f: float(getattr(obs[k], f)[i]) for f in (
                    'reference_position', 'reference_velocity', 'base_velocity')}),) \
                    if four else ()
                scalar = singles[i](k * 0.001, float(xs[k, i]), float(vs[k, i]), *one)
                assert isinstance(scalar, float) and scalar == forces[i]  # bit for bit
    # The scalar laws as written before (bit for bit).
    p = controllers.pid(0.2, 30.0, 12.0, 4.0, 0.001)
    integral = 0.0
    for x, v in zip(xs[:, 0], vs[:, 0], strict=True):
        integral += (0.2 - x) * 0.001
        assert p(0.0, float(x), float(v)) == 30.0 * (0.2 - x) + 12.0 * integral - 4.0 * v
    assert controllers.damping(0.7)(0.0, 0.1, -0.5) == 0.35
    ff = controllers.pid_coulomb(0.0, 0.0, 0.0, 0.001, coulomb=0.6)
    belt = SimpleNamespace(reference_position=math.nan, reference_velocity=math.nan,
                           base_velocity=0.4)
    assert ff(0.0, 0.0, 0.0, belt) == -0.6  # cancels the belt's drag F_C sgn(v_belt)
