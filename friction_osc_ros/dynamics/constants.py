"""The numerical constants of the engines, in one table (rk, switch, event, kernel, engine).

numba compiles module-level floats and ints as constants, so the compiled kernel reads the same
values as the pure-Python engines. Times are non-dimensional (t = omega tau).
"""
import enum


class Mode(enum.IntEnum):
    """Regular paths of motion (section 2.3); the slip sign is that of v_rel = v0 - x'.

    An int enum so that the compiled kernel, the engines and the solve_ivp reference share one
    vocabulary (numba sees the integer values).
    """

    SLIP_POS = 0
    SLIP_NEG = 1
    STICK = 2
    TRANSITION_POS = 3
    TRANSITION_NEG = 4

    @property
    def label(self) -> str:
        """Short name: 'slip+', 'slip-', 'stick', 'transition+', 'transition-'."""
        return _LABELS[self]


_LABELS = {Mode.SLIP_POS: 'slip+', Mode.SLIP_NEG: 'slip-', Mode.STICK: 'stick',
           Mode.TRANSITION_POS: 'transition+', Mode.TRANSITION_NEG: 'transition-'}

# Step-size control of the embedded Dormand-Prince 5(4) method (scipy's `rk.py` names).
#: Safety factor of the step-size update.
SAFETY = 0.9
#: Smallest and largest step-size change factor per step.
MIN_FACTOR = 0.2
MAX_FACTOR = 10.0
#: Exponent of the error ratio: -1 / (error estimator order 4 + 1).
ERROR_EXPONENT = -0.2
#: First step tried (non-dimensional), unless the largest step is smaller.
FIRST_STEP = 1e-2
#: A step shorter than this times max(1, |t|) is an underflow (the method failed).
MIN_RELATIVE_STEP = 1e-15
#: A remaining span shorter than this times max(1, |t|) is merged into the step before it.
SLIVER_RELATIVE = 1e-12

# Switch model.
#: Largest step over max(1, eta) (keeps each guard's extremum bracketed by one step).
MAX_STEP_FRACTION = 0.5
#: The absolute tolerance on the velocity is at most this fraction of the band half width.
BAND_TOLERANCE_FRACTION = 1e-3
#: Default relative tolerance of the switch engine and the kernel.
SWITCH_RTOL = 1e-10

# Event location.
#: Root-finding tolerances on event times (non-dimensional), close to machine precision.
ROOT_XTOL = 1e-15
ROOT_RTOL = 4.0 * 2.220446049250313e-16
#: Bisections of the kernel's event location (2^-60 of a step: below the rounding of t).
BISECTIONS = 60
#: A guard that comes within this many units of the state scale of zero at a local minimum counts
#: as a grazing contact (an event) rather than a near miss.
GRAZE_RELATIVE = 1e-12
#: A mode that starts on its boundary leaves it at once only if the guard's rate is below
#: -(this factor x the grazing tolerance); smaller rates are rounding of a tangential start.
RATE_TOLERANCE_FACTOR = 1e3
#: Zero-length mode changes allowed in a row before the engine declares a chattering state.
MAX_INSTANT_SWITCHES = 8
#: Samples used to find where a guard that starts on its boundary turns back.
ARGMAX_SAMPLES = 9
#: Floor of the state scale (m) used for tolerances when every physical scale is zero.
SCALE_FLOOR = 1e-9

# LuGre's Rosenbrock method (ode23s), for `lugre.LuGreEngine` and `lugre_kernel`.
#: ode23s's coefficients: d = 1 / (2 + sqrt 2), e32 = 6 + sqrt 2.
LUGRE_D = 1.0 / (2.0 + 2.0 ** 0.5)
LUGRE_E32 = 6.0 + 2.0 ** 0.5
#: Default relative tolerance; the absolute ones are this times the bristle and band scales.
LUGRE_RTOL = 1e-7
#: Step-size control of a third-order error estimate (ode23s's factors).
LUGRE_SAFETY, LUGRE_MIN_FACTOR, LUGRE_MAX_FACTOR, LUGRE_EXPONENT = 0.8, 0.1, 5.0, -1.0 / 3.0
#: First step tried, as a fraction of the bristle period over 2 pi (1 / sqrt(sigma_0 / k)).
LUGRE_FIRST_STEP_FRACTION = 0.1


class Status(enum.StrEnum):
    """The one status vocabulary of every engine, compiled or not (scipy's `OdeSolver`).

    An engine is 'running' until it fails; an advance ends 'finished' (the target reached),
    'budget' (its work budget ran out first: call again) or 'failed'.
    """

    RUNNING = 'running'
    FINISHED = 'finished'
    BUDGET = 'budget'
    FAILED = 'failed'


class KernelCode(enum.IntEnum):
    """What a compiled advance returns (numba sees the integers); `status` is its Status."""

    FINISHED = 0
    BUDGET = 1
    UNDERFLOW = 2
    CHATTER = 3
    FULL = 4  # the sample or event buffer is full: the caller empties it and goes on

    @property
    def status(self) -> Status:
        """The engines' status of this code."""
        return {KernelCode.FINISHED: Status.FINISHED,
                KernelCode.BUDGET: Status.BUDGET}.get(self, Status.FAILED)
