"""ament_python package definition: installs what `ros2 run` and `ros2 launch` look up."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'friction_osc_ros'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(include=[PACKAGE, PACKAGE + '.*']),
    package_data={PACKAGE: ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', sorted(glob('config/*.yaml'))
         + ['config/scenario.schema.json', 'config/fastdds_hil.xml']),
        ('share/' + PACKAGE + '/config/scenarios', sorted(glob('config/scenarios/*.yaml'))),
        ('share/' + PACKAGE + '/config/campaigns', sorted(glob('config/campaigns/*.yaml'))),
        ('share/' + PACKAGE + '/config/tuning', sorted(glob('config/tuning/*.yaml'))),
        ('share/' + PACKAGE + '/config/foxglove', sorted(glob('config/foxglove/*.json'))),
        ('share/' + PACKAGE + '/config/ros2_control',
         sorted(glob('config/ros2_control/*.yaml'))),
        ('share/' + PACKAGE + '/urdf', sorted(glob('urdf/*.urdf'))),
        ('share/' + PACKAGE + '/launch', sorted(glob('launch/*.launch.py'))),
    ],
    python_requires='>=3.10',
    # ROS packages (rclpy, message packages) are not listed here: on a ROS install they come
    # from apt/rosdep (package.xml). The `wheels` extra is the PyPI route for machines without
    # ROS, where ROS 2 Jazzy is installed from wheels.
    install_requires=['numpy', 'scipy', 'matplotlib', 'mcap', 'mcap-ros2-support', 'PyYAML',
                      'tqdm', 'zstandard'],
    extras_require={
        # The ROS 2 Jazzy PyPI wheels, and numba for the compiled sweep kernel (optional: the
        # pure-Python path gives the same results, slower).
        'wheels': ['ros-jazzy-rclpy[fastrtps]', 'ros-jazzy-common-interfaces', 'numba'],
        # The Foxglove WebSocket server of sim_node (`foxglove_port`).
        'foxglove': ['foxglove-sdk', 'websockets'],
        # friction_osc_campaign: the results table (Parquet), and dask for clusters.
        'campaign': ['pyarrow'],
        'dask': ['pyarrow', 'dask[distributed]'],
        'test': ['pytest', 'pytest-timeout', 'hypothesis', 'rosbags', 'pymcap-cli', 'ruff', 'mypy',
                 'urdf-parser-py', 'foxglove-sdk', 'websockets', 'jsonschema',
                 'colcon-common-extensions', 'pyarrow', 'dask[distributed]'],
        # `make docs`: the Sphinx site (numpydoc API reference, Markdown pages).
        'docs': ['sphinx', 'numpydoc', 'myst-parser', 'pydata-sphinx-theme'],
    },
    zip_safe=True,
    maintainer='friction_osc_ros maintainers',
    maintainer_email='friction-osc@example.org',
    description='Dry-friction oscillator with moving base as a ROS 2 plant and workbench.',
    license='Apache-2.0',
    entry_points={
        'pytest11': ['friction_osc_ros = friction_osc_ros.testing.pytest_plugin'],
        'console_scripts': [
            # Through `entry`: signals are caught before the heavy imports (see entry.py).
            'sim_node = friction_osc_ros.entry:sim_node',
            'demo_controller = friction_osc_ros.entry:demo_controller',
            'replay_node = friction_osc_ros.entry:replay_node',
            'phase_portrait = friction_osc_ros.entry:phase_portrait',
            'friction_osc_figures = friction_osc_ros.entry:friction_osc_figures',
            'friction_osc_test = friction_osc_ros.entry:friction_osc_test',
            'friction_osc_identify = friction_osc_ros.entry:friction_osc_identify',
            'friction_osc_campaign = friction_osc_ros.entry:friction_osc_campaign',
            'friction_osc_tune = friction_osc_ros.entry:friction_osc_tune',
            'controller_node = friction_osc_ros.entry:controller_node',
        ],
    },
)
