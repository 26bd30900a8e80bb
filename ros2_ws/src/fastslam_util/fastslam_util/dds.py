"""The DDS settings the nodes run with: the Fast DDS profile of this package.

``config/fastdds_profiles.xml`` (installed in ``share/fastslam_util/config``) sets what ROS QoS
cannot: reliable readers acknowledge at once, writers heartbeat every 100 ms, participants
announce themselves every second (the file says why). Fast DDS reads it from
``FASTRTPS_DEFAULT_PROFILES_FILE`` when a process creates its first participant: every node
takes it itself before ``rclpy.init`` (:func:`use_profile`, from ``fastslam_util.node.run_node``),
and so do the runner's own participant and the benchmarks, whoever started them (``ros2 run``,
a launch file, by hand); whoever starts other processes puts it in their environment
(:func:`dds_environment`). A user's own profile file, or another middleware, is left alone.
"""
import os
from pathlib import Path

from ament_index_python.packages import get_package_share_directory

PROFILES_VARIABLE = 'FASTRTPS_DEFAULT_PROFILES_FILE'
# Fast DDS 3 (after Jazzy) reads this one; a user who set either keeps their file.
USER_PROFILE_VARIABLES = (PROFILES_VARIABLE, 'FASTDDS_DEFAULT_PROFILES_FILE')
FAST_DDS_RMWS = ('', 'rmw_fastrtps_cpp', 'rmw_fastrtps_dynamic_cpp')


def profiles_path():
    """Path of the installed Fast DDS profile file."""
    return Path(get_package_share_directory('fastslam_util'), 'config', 'fastdds_profiles.xml')


def profile_setting(env=None):
    """``{FASTRTPS_DEFAULT_PROFILES_FILE: path}`` that loads the nodes' profile in ``env``
    (default the current environment); empty if it names a profile file of its own or
    another middleware."""
    env = os.environ if env is None else env
    if (env.get('RMW_IMPLEMENTATION', '') in FAST_DDS_RMWS
            and not any(env.get(name) for name in USER_PROFILE_VARIABLES)):
        return {PROFILES_VARIABLE: str(profiles_path())}
    return {}


def use_profile():
    """Load the nodes' profile in this process (call before ``rclpy.init``): sets
    :func:`profile_setting` in ``os.environ``, which Fast DDS reads at its first participant."""
    os.environ.update(profile_setting())


def dds_environment(env=None):
    """A copy of ``env`` (default the current environment) with :func:`profile_setting`."""
    env = dict(os.environ if env is None else env)
    return dict(env, **profile_setting(env))
