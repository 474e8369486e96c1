"""The node's parameters: declared with descriptors (description, unit, range), validated together.

Defaults here are the ones in config/default.yaml (a test checks that they agree).
"""
import array
from dataclasses import asdict, dataclass, field, fields
import math
from typing import Any, Optional

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

from ..dynamics import dissipativity_violation, EngineMethod, OscillatorParams
from ..dynamics.params import FIELD_NAMES, FRICTION_LAWS, step_resolution_violation, UNITS
from ..scenario import Scenario
from ..yamlfile import show
from .realtime import GC_POLICIES, parse_cores


@dataclass(frozen=True)
class ParamSpec:
    """One declared parameter."""

    name: str
    default: Any
    description: str
    unit: str = ''
    low: Optional[float] = None
    high: Optional[float] = None
    choices: tuple[str, ...] = ()
    read_only: bool = False
    #: Taken as text whatever its YAML type (`-p cpu_affinity:=1` is the text '1').
    any_type: bool = False

    def descriptor(self) -> ParameterDescriptor:
        """The ParameterDescriptor rclpy enforces (type, range, read_only)."""
        text = f'{self.description} [{self.unit}]' if self.unit else self.description
        constraints = ''
        if self.choices:
            constraints = 'one of: ' + ', '.join(self.choices)
        elif self.low is not None:
            constraints = f'{self.low} <= value <= {self.high} {self.unit}'.rstrip()
        descriptor = ParameterDescriptor(name=self.name, description=text,
                                         additional_constraints=constraints,
                                         read_only=self.read_only,
                                         dynamic_typing=self.any_type)
        if self.low is not None and self.high is not None:
            if isinstance(self.default, int) and not isinstance(self.default, bool):
                descriptor.integer_range = [IntegerRange(
                    from_value=int(self.low), to_value=int(self.high), step=1)]
            else:
                descriptor.floating_point_range = [FloatingPointRange(
                    from_value=float(self.low), to_value=float(self.high), step=0.0)]
        return descriptor


_PHYSICS = OscillatorParams()


def _param(default: Any, description: str, unit: str = '', low: Optional[float] = None,
           high: Optional[float] = None, *, choices: tuple[str, ...] = (),
           read_only: bool = False, any_type: bool = False) -> Any:
    """A `Settings` field with its parameter spec (the one table of the node's parameters)."""
    return field(default=default, metadata={'spec': dict(
        description=description, unit=unit, low=low, high=high, choices=choices,
        read_only=read_only, any_type=any_type)})


@dataclass(frozen=True)
class Settings:
    """Every sim_node parameter, validated, typed: the loop swaps in a whole new one.

    Each field's metadata is its declaration (description, unit, range, read_only): `SPECS`.
    """

    mass: float = _param(
        _PHYSICS.mass, 'Mass m', UNITS['mass'], 1e-6, 1e6)
    stiffness: float = _param(
        _PHYSICS.stiffness, 'Spring stiffness k', UNITS['stiffness'],
        1e-6, 1e9)
    normal_force: float = _param(
        _PHYSICS.normal_force, 'Normal force Fn', UNITS['normal_force'],
        0.0, 1e9)
    mu_static: float = _param(
        _PHYSICS.mu_static, 'Static friction coefficient mu_s', '', 0.0, 10.0)
    mu_kinetic: float = _param(
        _PHYSICS.mu_kinetic,
        'Kinetic friction coefficient mu_k (<= mu_static)', '', 0.0, 10.0)
    friction_law: str = _param(
        _PHYSICS.friction_law,
        "Friction law: 'coulomb' (eq. 4), 'exponential' (eq. 8), 'stribeck' "
        "(Stribeck curve with viscous damping) or 'lugre' (bristle dynamics, LuGre 1995)",
        choices=FRICTION_LAWS)
    decay: float = _param(
        _PHYSICS.decay, 'Decay delta of the exponential law', UNITS['decay'],
        0.0, 1e6)
    stick_band: float = _param(
        _PHYSICS.stick_band, 'Stick band vbar of the switch model',
        UNITS['stick_band'], 1e-9, 1.0)
    base_velocity: float = _param(
        _PHYSICS.base_velocity,
        'Belt speed v0 (the base_velocity topic overrides it at run time; at most '
        'max_base_velocity in magnitude)', UNITS['base_velocity'], -100.0, 100.0)
    drive_amplitude: float = _param(
        _PHYSICS.drive_amplitude, 'Harmonic drive amplitude F0',
        UNITS['drive_amplitude'], -1e9, 1e9)
    drive_frequency: float = _param(
        _PHYSICS.drive_frequency, 'Harmonic drive frequency Omega',
        UNITS['drive_frequency'], 0.0, 1e4)
    stribeck_velocity: float = _param(
        _PHYSICS.stribeck_velocity,
        'Stribeck velocity v_s of the stribeck law', UNITS['stribeck_velocity'], 1e-9, 1e3)
    stribeck_exponent: float = _param(
        _PHYSICS.stribeck_exponent,
        'Stribeck exponent i of the stribeck law', '', 1e-3, 10.0)
    viscous_damping: float = _param(
        _PHYSICS.viscous_damping,
        'Viscous friction sigma_2 of the stribeck and lugre laws', UNITS['viscous_damping'],
        0.0, 1e6)
    bristle_stiffness: float = _param(
        _PHYSICS.bristle_stiffness,
        'Bristle stiffness sigma_0 of the lugre law', UNITS['bristle_stiffness'], 1e-3,
        1e12)
    bristle_damping: float = _param(
        _PHYSICS.bristle_damping,
        'Bristle damping sigma_1 of the lugre law (at most sigma_2 F_C / (F_S - F_C): '
        'larger values are rejected, the friction would not be dissipative)',
        UNITS['bristle_damping'], 0.0, 1e9)
    initial_position: float = _param(
        0.0, 'Initial position x0 (used at start and reset)', 'm',
        -1e6, 1e6)
    initial_velocity: float = _param(
        0.0, 'Initial velocity x0 (used at start and reset)', 'm/s',
        -1e3, 1e3)
    engine: str = _param(
        'switch', "Engine: 'switch' (switch model) or 'event' (band-free)",
        choices=tuple(str(m) for m in EngineMethod), read_only=True)
    rate: float = _param(
        1000.0, 'State publication rate in realtime mode', 'Hz', 1.0, 10000.0,
        read_only=True)
    step_size: float = _param(
        0.001, 'Simulated time per step in lockstep mode', 's', 1e-6, 1.0,
        read_only=True)
    time_mode: str = _param(
        'realtime',
        "'realtime' (wall clock x real_time_factor) or 'lockstep' (simulated, /clock)",
        choices=('realtime', 'lockstep'), read_only=True)
    real_time_factor: float = _param(
        1.0, 'Simulated seconds per wall second (realtime mode)', '',
        0.01, 100.0)
    clock_check_timeout: float = _param(
        3.5,
        'Lockstep: how long the start waits to discover another /clock publisher on the '
        'domain, and refuses to start if one exists (0 = no check; a DDS discovery '
        'announcement can take 3 s on a loaded machine)', 's', 0.0, 30.0,
        read_only=True)
    wait_for_command: bool = _param(
        False,
        'Lockstep: advance to step k+1 only after a force command answers state k',
        read_only=True)
    command_wait_timeout: float = _param(
        1.0,
        'Lockstep with wait_for_command: wall time to wait for a command (counted)', 's',
        0.0, 60.0)
    start_paused: bool = _param(
        False, 'Start paused (advance with ~/step or ~/pause false)',
        read_only=True)
    command_timeout: float = _param(
        0.5,
        'Force command falls back to 0 after this much simulated time without one '
        '(0 disables)', 's', 0.0, 3600.0)
    max_base_velocity: float = _param(
        10.0, 'Base velocity commands beyond this are rejected',
        'm/s', 0.0, 100.0)
    max_force: float = _param(
        1000.0, 'Force commands beyond this are rejected', 'N', 0.0, 1e9)
    joint_name: str = _param(
        'mass', 'Joint name in joint_states (and frame_id of friction); '
        'not empty', read_only=True)
    record: bool = _param(
        False, 'Record everything published and received to MCAP',
        read_only=True)
    record_path: str = _param(
        '',
        "MCAP file to write ('' = bags/friction_oscillator_<time>.mcap); never overwritten",
        read_only=True)
    controller_name: str = _param(
        '', "What controls the plant, for the log's metadata (friction_osc_test sets it to the "
        "controller's command in a scenario run)", read_only=True)
    scenario: str = _param(
        '',
        "A controller-test scenario (YAML, config/scenarios/) to play: its plant, inputs "
        "and realism replace the parameters above; lockstep, one force_command per "
        "controller period; the node exits 0 at its end ('' = none)", read_only=True)
    realism: str = _param(
        '',
        "Sensor and actuator realism (YAML with the `sensors`, `actuator` and `seed` keys "
        "of a scenario): joint_states then carries what the sensors measure "
        "('' = none)", read_only=True)
    seed: int = _param(
        -1, "Seed of the realism's random streams (-1 = the file's own)",
        read_only=True)
    foxglove_port: int = _param(
        0,
        'Serve the plant to the Foxglove app on this WebSocket port (foxglove-sdk; 0 = off)',
        '', 0, 65535, read_only=True)
    foxglove_address: str = _param(
        '127.0.0.1',
        "Address the Foxglove WebSocket server listens on ('0.0.0.0': every interface)",
        read_only=True)
    thread_priority: int = _param(
        0, 'SCHED_FIFO priority of the plant loop thread (0 = normal scheduling; needs '
        'CAP_SYS_NICE or RLIMIT_RTPRIO, else one warning and normal scheduling)', '', 0, 99,
        read_only=True)
    helper_priority: int = _param(
        0, "SCHED_FIFO priority of the node's other threads (executor, recorder, DDS, "
        'Foxglove), below thread_priority: a thread holding the GIL is then never descheduled '
        'by normal-priority load while the loop waits for it (0 = normal scheduling)', '', 0,
        98, read_only=True)
    gil_switch_interval: float = _param(
        0.0, "Python's thread switch interval in the node (sys.setswitchinterval): how long "
        "another thread may keep the GIL the loop asks for (0 = Python's 5 ms; 2e-4 for HIL)",
        's', 0.0, 0.01, read_only=True)
    cpu_affinity: str = _param(
        '', "Cores of the plant loop thread: '1', '0,2' or '0-1' as text, or an integer "
        "array [1] as controller_manager takes it (the other threads are kept off them where "
        "cores remain; '' = any)", read_only=True, any_type=True)
    lock_memory: bool = _param(
        False, 'mlockall after start-up: no page faults on the deadline path (needs '
        'CAP_IPC_LOCK or enough RLIMIT_MEMLOCK, else one warning)', read_only=True)
    gc_policy: str = _param(
        'default', "Garbage collector: 'default' (Python's), or 'deadline' (the start-up heap "
        'frozen, automatic collections off, young collections between steps with slack)',
        choices=GC_POLICIES, read_only=True)
    strict: bool = _param(
        False, 'Refuse a model that breaks its own assumptions (a LuGre bristle_damping above '
        'the dissipativity bound) instead of running it with a warning')


SPECS: tuple[ParamSpec, ...] = tuple(ParamSpec(f.name, f.default, **f.metadata['spec'])
                                     for f in fields(Settings))
SPEC_BY_NAME = {spec.name: spec for spec in SPECS}
PHYSICS_FIELDS = FIELD_NAMES


def settings(values: dict[str, Any]) -> Settings:
    """`Settings` from a full parameter dict (ints given for floats become floats).

    A parameter of any type is kept as text: an integer array [0, 1] as '0,1'.
    """
    typed: dict[str, Any] = {spec.name: as_text(values[spec.name]) if spec.any_type
                             else type(spec.default)(values[spec.name]) for spec in SPECS}
    return Settings(**typed)


def as_text(value: Any) -> str:
    """A parameter given as text, a number or an array, as text ('0,1' for [0, 1])."""
    if isinstance(value, (list, tuple, array.array)):
        return ','.join(str(item) for item in value)
    return str(value)


def settings_values(s: Settings) -> dict[str, Any]:
    """The parameter dict of a `Settings`."""
    return asdict(s)


def defaults() -> dict[str, Any]:
    """Every parameter at its default."""
    return {spec.name: spec.default for spec in SPECS}


def scenario_values(values: dict[str, Any], scenario: Scenario) -> dict[str, Any]:
    """`values` with what a scenario sets: its plant, lockstep, one command per period."""
    sc = scenario
    if sc.command_wait_timeout is not None:
        values = dict(values, command_wait_timeout=sc.command_wait_timeout)
    return dict(values, **sc.params.as_dict(), initial_position=sc.initial_position,
                initial_velocity=sc.initial_velocity, engine=sc.engine,
                step_size=sc.step_size, time_mode='lockstep', wait_for_command=True,
                command_timeout=0.0, start_paused=False,
                max_base_velocity=max(values['max_base_velocity'],
                                      abs(sc.params.base_velocity)))


def units() -> dict[str, str]:
    """Unit of every parameter (for the recorded metadata)."""
    return {spec.name: spec.unit for spec in SPECS}


def check(values: dict[str, Any]) -> Optional[str]:
    """Reason the full parameter set `values` is invalid, or None.

    Checks each value (choices, finiteness, range) and the rules between them: the model's own
    (`OscillatorParams`), the belt speed within the command limit, wait_for_command only in
    lockstep, and the step against the model's fastest oscillation (`MAX_PHASE_PER_STEP`).
    """
    for name, value in values.items():
        spec = SPEC_BY_NAME.get(name)
        if spec is None:
            continue
        if spec.choices and value not in spec.choices:
            return f'`{name}` must be one of {spec.choices}, got {value!r}'
        if isinstance(value, float) and not math.isfinite(value):
            return f'`{name}` must be finite, got {value!r}'
        if spec.low is not None and spec.high is not None and isinstance(
                value, (int, float)) and not spec.low <= value <= spec.high:
            unit = f' {spec.unit}' if spec.unit else ''
            return f'`{name}` must be within [{spec.low:g}, {spec.high:g}]{unit}, got {value!r}'
    if not values['joint_name']:
        return '`joint_name` must not be empty'
    if values['helper_priority'] and not values['helper_priority'] < values['thread_priority']:
        return (f"`helper_priority` ({values['helper_priority']}) must be below "
                f"`thread_priority` ({values['thread_priority']}): the loop comes first")
    try:
        parse_cores(values['cpu_affinity'])
    except ValueError as error:
        return f'`cpu_affinity` {show(values["cpu_affinity"])}: {error}'
    try:
        p = physics(values)
    except ValueError as error:
        return str(error)
    reason = dissipativity_violation(p)
    if reason is not None and values['strict']:
        return f'{reason} (`strict` is true)'
    if abs(values['base_velocity']) > values['max_base_velocity']:
        return (f"`base_velocity` ({values['base_velocity']!r} m/s) exceeds "
                f"`max_base_velocity` ({values['max_base_velocity']!r} m/s)")
    if values['wait_for_command'] and values['time_mode'] != 'lockstep':
        return ('`wait_for_command` needs `time_mode` lockstep (a realtime plant steps on the '
                'clock and does not wait for answers)')
    if values['time_mode'] == 'lockstep':
        step, what = values['step_size'], f"`step_size` ({values['step_size']:g} s)"
    else:
        step = values['real_time_factor'] / values['rate']
        what = (f"a step of real_time_factor / rate = {step:g} s "
                f"(`rate` {values['rate']:g} Hz)")
    return step_resolution_violation(p, step, what)


def model_warning(s: Settings) -> Optional[str]:
    """What is wrong with an accepted model (`strict` false), with what it may do, or None.

    A LuGre sigma_1 above the dissipativity bound: the friction can inject power up to
    (sigma_1 (F_S - F_C) / F_C - sigma_2) v_rel^2 (docs/model.md section 9).
    """
    p = physics(settings_values(s))
    reason = dissipativity_violation(p)
    if reason is None:
        return None
    f_c, f_s = p.mu_kinetic * p.normal_force, p.mu_static * p.normal_force
    gain = p.bristle_damping * (f_s - f_c) / f_c - p.viscous_damping
    speed = max(abs(p.base_velocity), p.stribeck_velocity)
    return (f'{reason}: it may inject up to {gain:.3g} N s/m x v_rel^2 of power '
            f'({gain * speed ** 2:.3g} W at {speed:g} m/s); set strict:=true to refuse it')


def physics(values: dict[str, Any]) -> OscillatorParams:
    """The model named by the parameter set `values` (validated)."""
    return OscillatorParams(**{name: values[name] for name in PHYSICS_FIELDS})
