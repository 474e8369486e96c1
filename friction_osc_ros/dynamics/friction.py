"""Friction laws (section 2.2): slip force at a relative velocity and the static limit.

All forces are expressed as spring deflections lambda/k [m] (the paper's form); the engines
multiply by k on output. Relative velocity v_rel = v0 - x' [m/s] is the belt's velocity relative
to the mass; friction acts along it.
"""
from dataclasses import dataclass
from typing import Protocol

from .laws import exp, SlipCurve, stribeck_curve, stribeck_slope, traits
from .params import OscillatorParams


class FrictionLaw(Protocol):
    """A friction characteristic: slip force and static limit, both over k [m]."""

    @property
    def static_limit(self) -> float:
        """mu_s u0 [m]: the largest static friction over k (eq. 6)."""

    def slip_magnitude(self, speed: float) -> float:
        """abs(lambda)/k [m] in slip at relative speed `speed` = abs(v_rel) > 0 [m/s]."""

    def slip_slope(self, speed: float) -> float:
        """d abs(lambda) / d abs(v_rel) / k [m s/m], for Jacobians and grazing tests."""


@dataclass(frozen=True)
class CoulombLaw:
    """Coulomb's law (eq. 4): lambda/k = mu_k u0 sgn(v_rel), static limit mu_s u0 (eq. 6)."""

    kinetic: float
    static_limit: float

    def slip_magnitude(self, speed: float) -> float:
        """Return mu_k u0 whatever the speed."""
        return self.kinetic

    def slip_slope(self, speed: float) -> float:
        """Return 0: Coulomb friction does not depend on the speed."""
        return 0.0


@dataclass(frozen=True)
class ExponentialLaw:
    """Negative-slope law (eq. 8 with the physical + sign, docs/model.md section 1).

    lambda/k = u0 [mu_k + (mu_s - mu_k) exp(-delta abs(v_rel))] sgn(v_rel).
    """

    kinetic: float
    static_limit: float
    decay: float

    def slip_magnitude(self, speed: float) -> float:
        """Return u0 [mu_k + (mu_s - mu_k) exp(-delta abs(v_rel))]."""
        return self.kinetic + (self.static_limit - self.kinetic) * exp(-self.decay * speed)

    def slip_slope(self, speed: float) -> float:
        """Return -delta u0 (mu_s - mu_k) exp(-delta abs(v_rel)) (the negative slope)."""
        return -self.decay * (self.static_limit - self.kinetic) * exp(-self.decay * speed)


@dataclass(frozen=True)
class StribeckLaw:
    """Stribeck curve with viscous damping, over k (Canudas de Wit et al. 1995, eq. 2-3).

    lambda/k = [u0 mu_k + u0 (mu_s - mu_k) exp(-abs(v_rel / v_s)^i)] sgn(v_rel)
    + (sigma_2 / k) v_rel. Exponent 1, v_s = 1/delta and sigma_2 = 0 is the exponential law.
    """

    kinetic: float
    static_limit: float
    velocity: float
    exponent: float
    damping: float  # sigma_2 / k [s]

    def slip_magnitude(self, speed: float) -> float:
        """Return u0 [mu_k + (mu_s - mu_k) exp(-(v / v_s)^i)] + sigma_2 v / k at v = speed."""
        return (stribeck_curve(speed, self.kinetic, self.static_limit - self.kinetic,
                               self.velocity, self.exponent) + self.damping * speed)

    def slip_slope(self, speed: float) -> float:
        """Return the derivative of `slip_magnitude` with respect to the speed."""
        return stribeck_slope(speed, self.static_limit - self.kinetic, self.velocity,
                              self.exponent) + self.damping




def make_law(params: OscillatorParams) -> FrictionLaw:
    """Build the friction law named by ``params.friction_law``.

    For 'lugre' it is the Stribeck curve with viscous damping: the friction of steady slip (the
    LuGre model's dynamics are in `lugre.LuGreEngine`).
    """
    a, b = params.kinetic_deflection, params.static_deflection
    curve = traits(params.friction_law).slip_curve
    if curve is SlipCurve.CONSTANT:
        return CoulombLaw(kinetic=a, static_limit=b)
    if curve is SlipCurve.STRIBECK:  # (LuGre's steady-state slip curve too)
        return StribeckLaw(kinetic=a, static_limit=b, velocity=params.stribeck_velocity,
                           exponent=params.stribeck_exponent,
                           damping=params.viscous_damping / params.stiffness)
    return ExponentialLaw(kinetic=a, static_limit=b, decay=params.decay)
