"""The core imports with rclpy and the message packages made unimportable."""
import pathlib
import subprocess
import sys

PACKAGE_ROOT = pathlib.Path(__file__).resolve().parents[1]

PROBE = """
import sys
for name in ('rclpy', 'std_msgs', 'builtin_interfaces', 'fastslam_msgs', 'scipy'):
    sys.modules[name] = None  # any import of these now raises ImportError
import landmark_broker.core as core
assert core.FUSION_STRATEGIES == ('mean', 'inverse_covariance', 'covariance_intersection')
"""


def test_core_imports_without_ros():
    completed = subprocess.run([sys.executable, '-c', PROBE], cwd=PACKAGE_ROOT,
                               capture_output=True, text=True, timeout=60)
    assert completed.returncode == 0, completed.stderr
