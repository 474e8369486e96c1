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

pytestmark = [pytest.mark.ros, pytest.mark.slow]

PACKAGE = 'friction_osc_ros'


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
                       'friction_osc_figures', 'friction_osc_test'):
        path = install / 'lib' / PACKAGE / executable
        assert path.is_file() and path.stat().st_mode & stat.S_IXUSR, executable
    assert (install / 'share' / 'ament_index' / 'resource_index' / 'packages' / PACKAGE).exists()
    assert (install / 'share' / PACKAGE / 'package.xml').is_file()
    share = install / 'share' / PACKAGE
    for data in ('config/default.yaml', 'config/scenarios/pid_hunting.yaml',
                 'config/ros2_control/controllers.yaml', 'urdf/friction_oscillator.urdf',
                 'launch/ros2_control.launch.py'):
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
