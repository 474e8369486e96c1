"""Write the extract of rosdep's database that tests/test_package.py holds package.xml to.

    python tools/rosdep_extract.py /path/to/rosdistro > tests/data/rosdep_jazzy_noble.yaml

From a checkout of github.com/ros/rosdistro (its commit is recorded): for every key of
package.xml, where it resolves for ROS 2 Jazzy on Ubuntu noble (a Jazzy package, or its
rule in rosdep/base.yaml or rosdep/python.yaml), or that it does not.
"""
import subprocess
import sys
import xml.etree.ElementTree as ET

import yaml


def noble_rule(entry):
    """The Ubuntu noble rule of a rosdep entry (None: no rule for it)."""
    ubuntu = entry.get('ubuntu') if isinstance(entry, dict) else None
    if isinstance(ubuntu, dict) and not set(ubuntu) & {'pip', 'apt', 'source'}:
        ubuntu = ubuntu.get('noble', ubuntu.get('*'))
    return ubuntu


def main(rosdistro: str) -> None:
    def load(path):
        with open(f'{rosdistro}/{path}') as f:
            return yaml.safe_load(f)

    base, python, jazzy = load('rosdep/base.yaml'), load('rosdep/python.yaml'), \
        load('jazzy/distribution.yaml')
    packages = {p for name, repo in jazzy['repositories'].items()
                for p in repo.get('release', {}).get('packages', [name])
                if 'release' in repo}
    commit = subprocess.run(['git', '-C', rosdistro, 'rev-parse', 'HEAD'], capture_output=True,
                            text=True, check=True).stdout.strip()
    keys = {}
    for dep in ET.parse('package.xml').getroot():
        if not dep.tag.endswith('depend') or not dep.text:
            continue
        key = dep.text.strip()
        if key in packages:
            keys[key] = {'jazzy_package': True}
        elif key in base or key in python:
            keys[key] = {'file': 'rosdep/base.yaml' if key in base else 'rosdep/python.yaml',
                         'noble': noble_rule(base.get(key) or python.get(key))}
        else:
            keys[key] = {'unresolved': True}
    yaml.safe_dump({'rosdistro_commit': commit, 'distro': 'jazzy', 'platform': 'ubuntu noble',
                    'keys': keys}, sys.stdout, sort_keys=True)


if __name__ == '__main__':
    main(sys.argv[1])
