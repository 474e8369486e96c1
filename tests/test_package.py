"""Packaging: what colcon installs is what `ros2 run` looks up; config mirrors the defaults."""
import os
import shutil
import stat
import subprocess
import sys
import xml.etree.ElementTree as ET

from conftest import REPO
import pytest
import yaml

PACKAGE = 'friction_osc_ros'


@pytest.mark.ros
@pytest.mark.slow
def test_colcon_build_installs_what_ros2_run_needs(tmp_path):
    colcon = shutil.which('colcon', path=os.path.dirname(sys.executable))
    assert colcon, 'colcon-common-extensions is a test dependency'
    (tmp_path / 'src').mkdir()
    os.symlink(REPO, tmp_path / 'src' / PACKAGE)
    result = subprocess.run([colcon, 'build', '--base-paths', 'src'], cwd=tmp_path,
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    install = tmp_path / 'install' / PACKAGE
    for executable in ('sim_node', 'replay_node', 'demo_controller', 'phase_portrait',
                       'friction_osc_figures', 'friction_osc_test', 'friction_osc_campaign',
                       'friction_osc_tune', 'controller_node'):
        path = install / 'lib' / PACKAGE / executable
        assert path.is_file() and path.stat().st_mode & stat.S_IXUSR, executable
    assert (install / 'share' / 'ament_index' / 'resource_index' / 'packages' / PACKAGE).exists()
    assert (install / 'share' / PACKAGE / 'package.xml').is_file()
    share = install / 'share' / PACKAGE
    for data in ('config/default.yaml', 'config/scenarios/pid_hunting.yaml',
                 'config/ros2_control/controllers.yaml', 'urdf/friction_oscillator.urdf',
                 'launch/ros2_control.launch.py', 'config/tuning/pid_coulomb_positioning.yaml'):
        assert (share / data).is_file(), data


def test_package_xml_is_format3_ament_python_with_dependencies():
    root = ET.parse(os.path.join(REPO, 'package.xml')).getroot()
    assert root.get('format') == '3'
    assert root.findtext('name') == PACKAGE
    assert root.find('export/build_type').text == 'ament_python'
    depends = {e.text for e in root if e.tag.endswith('depend')}
    for dep in ('rclpy', 'std_msgs', 'sensor_msgs', 'geometry_msgs', 'std_srvs',
                'rosgraph_msgs', 'diagnostic_msgs', 'python3-numpy', 'python3-scipy',
                'python3-matplotlib'):
        assert dep in depends, dep
    assert any('mcap' in d for d in depends)


def test_default_config_mirrors_the_declared_parameters():
    from friction_osc_ros.ros.parameters import SPECS
    with open(os.path.join(REPO, 'config', 'default.yaml')) as f:
        declared = yaml.safe_load(f)['friction_oscillator']['ros__parameters']
    assert declared == {spec.name: spec.default for spec in SPECS}


@pytest.mark.parametrize('name', sorted(n for n in os.listdir(os.path.join(REPO, 'config'))
                                         if n.endswith('.yaml')))
def test_presets_are_valid_parameter_sets(name):
    from friction_osc_ros.ros import parameters
    with open(os.path.join(REPO, 'config', name)) as f:
        values = yaml.safe_load(f)['friction_oscillator']['ros__parameters']
    merged = {spec.name: spec.default for spec in parameters.SPECS}
    assert set(values) <= set(merged), set(values) - set(merged)
    merged.update(values)
    assert parameters.check(merged) is None


#: What provides each third-party module the package imports (its package.xml key), and the
#: modules only its optional features import (setup.py's extras: not rosdep keys).
PROVIDED_BY = {
    'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'matplotlib': 'python3-matplotlib',
    'yaml': 'python3-yaml', 'tqdm': 'python3-tqdm', 'pytest': 'python3-pytest',
    # rosdep's mcap-ros2-support is a pip rule: the pip package brings mcap, zstandard, lz4
    'mcap': 'mcap-ros2-support', 'mcap_ros2': 'mcap-ros2-support',
    'zstandard': 'mcap-ros2-support', 'lz4': 'mcap-ros2-support',
    **{name: name for name in ('rclpy', 'std_msgs', 'sensor_msgs', 'geometry_msgs', 'std_srvs',
                               'rosgraph_msgs', 'diagnostic_msgs', 'builtin_interfaces',
                               'rcl_interfaces', 'ament_index_python', 'launch', 'launch_ros')}}
OPTIONAL = ('numba', 'dask', 'pyarrow', 'foxglove', 'websockets')


def test_every_rosdep_key_resolves_on_noble_for_jazzy_and_covers_the_imports():
    """package.xml held to rosdep's database (an extract: tests/data/rosdep_jazzy_noble.yaml)."""
    import ast
    import pathlib
    with open(os.path.join(REPO, 'tests', 'data', 'rosdep_jazzy_noble.yaml')) as f:
        database = yaml.safe_load(f)
    root = ET.parse(os.path.join(REPO, 'package.xml')).getroot()
    keys = {e.text.strip() for e in root if e.tag.endswith('depend')}
    assert keys == set(database['keys']), (
        'package.xml and the extract differ: run tools/rosdep_extract.py on a rosdistro '
        f'checkout ({sorted(keys ^ set(database["keys"]))})')
    unresolved = sorted(k for k, v in database['keys'].items()
                        if not (v.get('jazzy_package') or v.get('noble')))
    assert not unresolved, f'no rosdep rule for jazzy on noble: {unresolved}'
    imported = set()
    for path in pathlib.Path(REPO, PACKAGE).rglob('*.py'):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                imported |= {a.name.split('.')[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
                imported.add(node.module.split('.')[0])
    third_party = {m for m in imported if m not in sys.stdlib_module_names and m != PACKAGE}
    uncovered = sorted(m for m in third_party - set(OPTIONAL)
                       if PROVIDED_BY.get(m) not in keys)
    assert not uncovered, f'imported, but no package.xml key provides them: {uncovered}'


def test_the_generated_reference_pages_are_committed_and_current():
    """docs/_generated/*.md are in the repository and equal what the code's tables make."""
    import importlib.util
    spec = importlib.util.spec_from_file_location(
        'interface_tables', os.path.join(REPO, 'docs', '_ext', 'interface_tables.py'))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    for name, text in module.pages().items():
        with open(os.path.join(REPO, 'docs', '_generated', name)) as f:
            assert f.read() == text, f'{name} is stale: python docs/_ext/interface_tables.py'
