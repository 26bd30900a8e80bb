"""fastslam_robot.core needs numpy and the standard library only: no rclpy, no messages."""
import os
from pathlib import Path
import subprocess
import sys

PACKAGE_ROOT = Path(__file__).resolve().parents[1]

CHECK = r"""
import importlib
import importlib.abc
import pkgutil
import sys


class BlockRos(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        top = name.split('.')[0]
        if top in ('rclpy', 'rosidl_runtime_py', 'builtin_interfaces') or top.endswith('_msgs'):
            raise ImportError(f'{name} is blocked')
        return None


sys.meta_path.insert(0, BlockRos())
import numpy.linalg
import numpy.random
before = set(sys.modules)
import fastslam_robot.core as core
for module in pkgutil.iter_modules(core.__path__):
    importlib.import_module('fastslam_robot.core.' + module.name)
added = {name.split('.')[0] for name in set(sys.modules) - before}
foreign = added - set(sys.stdlib_module_names) - {'numpy', 'fastslam_robot', 'fastslam_util'}
assert not foreign, foreign
from fastslam_robot.core import (FastSlamConfig, FastSlam, Observations, StepResult,
                                 InvalidInputError)
print('ok')
"""


def test_core_imports_without_ros():
    path = os.pathsep.join(filter(None, [str(PACKAGE_ROOT), os.environ.get('PYTHONPATH')]))
    result = subprocess.run([sys.executable, '-c', CHECK], cwd=PACKAGE_ROOT, capture_output=True,
                            text=True, timeout=60, env=dict(os.environ, PYTHONPATH=path))
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == 'ok'
