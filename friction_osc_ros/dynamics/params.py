"""Physical parameters of the oscillator (SI) and the paper's non-dimensional groups."""
from dataclasses import asdict, dataclass, fields, replace
import math
from typing import Any, Optional

from .laws import FRICTION_LAWS, LawTraits, traits

#: Units of every field, for logs and parameter descriptors.
UNITS = {
    'mass': 'kg', 'stiffness': 'N/m', 'normal_force': 'N', 'mu_static': '1', 'mu_kinetic': '1',
    'friction_law': '', 'decay': 's/m', 'stick_band': 'm/s', 'base_velocity': 'm/s',
    'drive_amplitude': 'N', 'drive_frequency': 'rad/s', 'stribeck_velocity': 'm/s',
    'stribeck_exponent': '1', 'viscous_damping': 'N s/m', 'bristle_stiffness': 'N/m',
    'bristle_damping': 'N s/m',
}


@dataclass(frozen=True)
class OscillatorParams:
    """Mass-spring oscillator on a belt with dry friction and a harmonic drive.

    Parameters
    ----------
    mass : float
        m [kg], > 0.
    stiffness : float
        k [N/m], > 0.
    normal_force : float
        Fn [N], >= 0.
    mu_static, mu_kinetic : float
        Static and kinetic friction coefficients, ``mu_static >= mu_kinetic >= 0``.
    friction_law : {'coulomb', 'exponential', 'stribeck', 'lugre'}
        Coulomb's law (eq. 4), the negative-slope exponential law (eq. 8, sign corrected),
        the Stribeck curve with viscous damping, F = [F_C + (F_S - F_C) exp(-abs(v_rel / v_s)^i)]
        sgn(v_rel) + sigma_2 v_rel with F_C = mu_k Fn, F_S = mu_s Fn, or the LuGre model
        (Canudas de Wit et al. 1995): bristle deflection z with dz/dt = v_rel - sigma_0 abs(v_rel)
        z / g(v_rel), F = sigma_0 z + sigma_1 dz/dt + sigma_2 v_rel, g the Stribeck curve.
    decay : float
        delta [s/m] of the exponential law, >= 0.
    stick_band : float
        vbar [m/s], the half width of the switch model's stick band, > 0.
    base_velocity : float
        v0 [m/s], belt speed.
    drive_amplitude : float
        F0 [N] of the harmonic force F0 cos(Omega tau).
    drive_frequency : float
        Omega [rad/s], >= 0.
    stribeck_velocity : float
        v_s [m/s] of the Stribeck law, > 0.
    stribeck_exponent : float
        i [1] of the Stribeck law, in (0, 10].
    viscous_damping : float
        sigma_2 [N s/m] of the Stribeck and LuGre laws, >= 0.
    bristle_stiffness : float
        sigma_0 [N/m] of the LuGre law, > 0.
    bristle_damping : float
        sigma_1 [N s/m] of the LuGre law, >= 0 (`lugre.dissipativity_violation` tells when it
        lets the friction put energy into the motion).
    """

    mass: float = 1.0
    stiffness: float = 1.0
    normal_force: float = 1.0
    mu_static: float = 1.0
    mu_kinetic: float = 0.8
    friction_law: str = 'coulomb'
    decay: float = 1.0
    stick_band: float = 1e-4
    base_velocity: float = 0.5
    drive_amplitude: float = 0.0
    drive_frequency: float = 0.0
    stribeck_velocity: float = 0.1
    stribeck_exponent: float = 2.0
    viscous_damping: float = 0.0
    bristle_stiffness: float = 1e5
    bristle_damping: float = 316.22776601683796  # sqrt(1e5): Table I of the LuGre paper

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == 'friction_law':
                if value not in FRICTION_LAWS:
                    raise ValueError(f'`friction_law` must be one of {FRICTION_LAWS}, '
                                     f'got {value!r}.')
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f'`{f.name}` must be a real number, got {value!r}.')
            if not math.isfinite(value):
                raise ValueError(f'`{f.name}` must be finite, got {value!r}.')
            object.__setattr__(self, f.name, float(value))
        _require(self.mass > 0, 'mass', 'must be positive', self.mass)
        _require(self.stiffness > 0, 'stiffness', 'must be positive', self.stiffness)
        _require(self.normal_force >= 0, 'normal_force', 'must be >= 0', self.normal_force)
        _require(self.mu_static >= 0, 'mu_static', 'must be >= 0', self.mu_static)
        _require(self.mu_kinetic >= 0, 'mu_kinetic', 'must be >= 0', self.mu_kinetic)
        _require(self.mu_kinetic <= self.mu_static, 'mu_kinetic',
                 f'must not exceed `mu_static` ({self.mu_static})', self.mu_kinetic)
        _require(self.decay >= 0, 'decay', 'must be >= 0', self.decay)
        _require(self.stick_band > 0, 'stick_band', 'must be positive', self.stick_band)
        _require(self.drive_frequency >= 0, 'drive_frequency', 'must be >= 0',
                 self.drive_frequency)
        _require(self.stribeck_velocity > 0, 'stribeck_velocity', 'must be positive',
                 self.stribeck_velocity)
        _require(0 < self.stribeck_exponent <= 10, 'stribeck_exponent', 'must be in (0, 10]',
                 self.stribeck_exponent)
        _require(self.viscous_damping >= 0, 'viscous_damping', 'must be >= 0',
                 self.viscous_damping)
        _require(self.bristle_stiffness > 0, 'bristle_stiffness', 'must be positive',
                 self.bristle_stiffness)
        _require(self.bristle_damping >= 0, 'bristle_damping', 'must be >= 0',
                 self.bristle_damping)
        if self.law_traits.bristles:  # g(v) >= F_C divides the bristle dynamics
            _require(self.mu_kinetic * self.normal_force > 0, 'mu_kinetic',
                     'times `normal_force` (F_C) must be positive for the lugre law',
                     self.mu_kinetic)

    @property
    def law_traits(self) -> LawTraits:
        """What the engines and analyses need to know of the friction law (`laws`)."""
        return traits(self.friction_law)

    # Derived quantities of section 2 (the paper's notation).
    @property
    def omega(self) -> float:
        """Natural frequency omega = sqrt(k/m) [rad/s]."""
        return math.sqrt(self.stiffness / self.mass)

    @property
    def u0(self) -> float:
        """Static deflection under the normal force, u0 = Fn/k [m]."""
        return self.normal_force / self.stiffness

    @property
    def u_s(self) -> float:
        """Static deflection under the drive amplitude, u_s = F0/k [m]."""
        return self.drive_amplitude / self.stiffness

    @property
    def eta(self) -> float:
        """Frequency ratio eta = Omega/omega [1]."""
        return self.drive_frequency / self.omega

    @property
    def kinetic_deflection(self) -> float:
        """a = mu_k u0 [m], centre of the slip circles (eq. 9-11)."""
        return self.mu_kinetic * self.u0

    @property
    def static_deflection(self) -> float:
        """b = mu_s u0 [m], the breakaway spring deflection (eq. 6)."""
        return self.mu_static * self.u0

    def replace(self, **changes: Any) -> 'OscillatorParams':
        """Return a validated copy with `changes` applied."""
        return replace(self, **changes)

    def as_dict(self) -> dict[str, Any]:
        """Return the fields as a plain dict (for logs and YAML)."""
        return asdict(self)


#: The published state must resolve the fastest oscillation of the model: at most this phase
#: [rad] of the natural, the drive or the bristle frequency per step (two steps per period).
MAX_PHASE_PER_STEP = math.pi


def step_resolution_violation(p: OscillatorParams, step: float, what: str) -> Optional[str]:
    """Why steps of `step` [s] cannot resolve the model's fastest oscillation, or None.

    `what` names the step in the message (sim_node's `step_size`, a scenario's).
    """
    frequencies = [(p.omega, 'natural frequency sqrt(stiffness/mass)'),
                   (p.drive_frequency, 'drive_frequency')]
    if p.law_traits.bristles:
        frequencies.append((math.sqrt(p.bristle_stiffness / p.mass),
                            'bristle frequency sqrt(bristle_stiffness/mass)'))
    for frequency, name in frequencies:
        if frequency * step > MAX_PHASE_PER_STEP:
            return (f'the {name} {frequency:.6g} rad/s has a period of '
                    f'{2 * math.pi / frequency:.3g} s, shorter than two steps: {what} cannot '
                    'resolve it (lower stiffness or drive_frequency, raise mass, or take '
                    'smaller steps)')
    return None


#: The field names of OscillatorParams, in order.
FIELD_NAMES: tuple[str, ...] = tuple(f.name for f in fields(OscillatorParams))


def _require(condition: bool, name: str, message: str, value: float) -> None:
    if not condition:
        raise ValueError(f'`{name}` {message}, got {value!r}.')
