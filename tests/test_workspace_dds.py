"""Two separate processes exchange every fastslam_msgs message type over DDS."""
import subprocess
import sys
from pathlib import Path

from message_samples import fastslam_message_types

HELPER = str(Path(__file__).with_name('dds_exchange.py'))


def test_every_message_type_crosses_process_boundary(nodes, ros_env):
    publisher = nodes.start('publisher', [sys.executable, HELPER, 'publish'])
    received = subprocess.run([sys.executable, HELPER, 'subscribe'], env=ros_env, text=True,
                              capture_output=True, timeout=60)
    assert received.returncode == 0, received.stderr
    assert publisher.poll() is None, nodes.output('publisher')
    # Only the helper's own lines: Fast DDS may log to stdout too.
    lines = dict(line.split(' ', 2)[1:] for line in received.stdout.splitlines()
                 if line.startswith('received '))
    expected = {t.__name__: 'equal' for t in fastslam_message_types()}
    assert lines == expected
