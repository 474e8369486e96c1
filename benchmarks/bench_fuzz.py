"""How often the switch engine fails (chattering) on random valid parameter sets with random
force commands, with eq. 19's stick field (x1' = v0/omega) beside x1' = x2 (same cases).

BENCH_FUZZ_SECONDS bounds the run (default 60 s); the seed is fixed.
"""
import math
import os
import random
import time

from common import row, VelocityStickField

from friction_osc_ros.dynamics import OscillatorParams, SwitchEngine

SECONDS = float(os.environ.get('BENCH_FUZZ_SECONDS', '60'))


def random_case(rng: random.Random):
    while True:
        p = OscillatorParams(
            mass=10 ** rng.uniform(-3, 3), stiffness=10 ** rng.uniform(-3, 4),
            normal_force=10 ** rng.uniform(-3, 3), mu_static=rng.uniform(0, 2), mu_kinetic=0.0,
            friction_law=rng.choice(['coulomb', 'exponential']),
            decay=10 ** rng.uniform(-2, 4), stick_band=10 ** rng.uniform(-9, -1),
            base_velocity=rng.uniform(-5, 5),
            drive_amplitude=rng.choice([0.0, 10 ** rng.uniform(-3, 3)]),
            drive_frequency=10 ** rng.uniform(-2, 2))
        p = p.replace(mu_kinetic=rng.uniform(0, p.mu_static))
        if max(p.omega, p.drive_frequency) * 1e-3 <= math.pi:  # what sim_node accepts
            limit = p.normal_force * p.mu_static * 1.0001
            return p, [rng.choice([0.0, rng.uniform(-limit, limit)]) for _ in range(300)]


def fails(engine_class, p, forces) -> bool:
    engine = engine_class(p)
    for k in range(1, 300):
        step = engine.advance_to(k * 1e-3, external_force=forces[k], max_pieces=2000)
        while step.status == 'budget':
            step = engine.advance_to(k * 1e-3, external_force=forces[k], max_pieces=2000)
        if step.status == 'failed':
            return True
    return False


def main() -> None:
    rng = random.Random(1)
    cases = failed_eq19 = failed_velocity = 0
    end = time.monotonic() + SECONDS
    while time.monotonic() < end:
        p, forces = random_case(rng)
        cases += 1
        failed_eq19 += fails(SwitchEngine, p, forces)
        failed_velocity += fails(VelocityStickField, p, forces)
    row('fuzz', 'random valid cases (0.3 s at 1 ms steps, random commands)', f'{cases}')
    row('fuzz', "switch engine failures, eq. 19 stick field x1' = v0/omega",
        f'{failed_eq19} ({100 * failed_eq19 / cases:.2f} %)')
    row('fuzz', "switch engine failures, stick field x1' = x2",
        f'{failed_velocity} ({100 * failed_velocity / cases:.2f} %)')


if __name__ == '__main__':
    main()
