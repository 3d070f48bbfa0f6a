"""Print the pinned requirement set of a venv (used by `make lock`).

The ROS wheels also install egg-info metadata for the Python packages they carry
(e.g. ``action_msgs`` inside ``ros-action-msgs``); those names are not installable
distributions, so they are left out of the lock file.
"""
import pathlib
import re
import subprocess
import sys
import sysconfig

site = pathlib.Path(sysconfig.get_paths()['purelib'])
embedded = {re.sub(r'-\d.*', '', p.name).lower().replace('_', '-') for p in site.glob('*.egg-info')}
frozen = subprocess.run([sys.executable, '-m', 'pip', 'freeze'], check=True,
                        capture_output=True, text=True).stdout.splitlines()
print('# Pinned, fully resolved dependency set (pip freeze of requirements.in).')
print('# Regenerate with `make lock` after editing requirements.in.')
for line in frozen:
    name = line.split('==')[0].lower().replace('_', '-')
    if name not in embedded and not line.startswith(('-e', '#')):
        print(line)
