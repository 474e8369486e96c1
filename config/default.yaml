# Default parameters of sim_node (node friction_oscillator); SI units.
# Mirrors the declared defaults (tests/test_config.py checks that they agree).
friction_oscillator:
  ros__parameters:
    mass: 1.0  # kg
    stiffness: 1.0  # N/m
    normal_force: 1.0  # N
    mu_static: 1.0
    mu_kinetic: 0.8
    friction_law: 'coulomb'
    decay: 1.0  # s/m
    stick_band: 0.0001  # m/s
    base_velocity: 0.5  # m/s
    drive_amplitude: 0.0  # N
    drive_frequency: 0.0  # rad/s
    stribeck_velocity: 0.1  # m/s
    stribeck_exponent: 2.0
    viscous_damping: 0.0  # N s/m
    bristle_stiffness: 100000.0  # N/m
    bristle_damping: 316.22776601683796  # N s/m
    initial_position: 0.0  # m
    initial_velocity: 0.0  # m/s
    engine: 'switch'
    rate: 1000.0  # Hz
    step_size: 0.001  # s
    time_mode: 'realtime'
    real_time_factor: 1.0
    clock_check_timeout: 3.5  # s
    wait_for_command: false
    command_wait_timeout: 1.0  # s
    start_paused: false
    command_timeout: 0.5  # s
    max_base_velocity: 10.0  # m/s
    max_force: 1000.0  # N
    joint_name: 'mass'
    record: false
    record_path: ''
    controller_name: ''
    scenario: ''
    realism: ''
    seed: -1
    foxglove_port: 0  # 0 = off; e.g. 8765 to watch the plant in the Foxglove app
    foxglove_address: '127.0.0.1'
    strict: false  # true: refuse a non-dissipative LuGre bristle_damping (default: run, warn)
    thread_priority: 0  # SCHED_FIFO priority of the loop thread (e.g. 80 for HIL; 0 = normal)
    helper_priority: 0  # SCHED_FIFO priority of the other threads, below thread_priority (70)
    gil_switch_interval: 0.0  # [s] Python's thread switch interval (0 = 5 ms; 2e-4 for HIL)
    cpu_affinity: ''  # cores of the loop thread, e.g. '1' ('' = any)
    lock_memory: false  # mlockall after start-up
    gc_policy: 'default'  # 'deadline': collections kept off the deadline path
