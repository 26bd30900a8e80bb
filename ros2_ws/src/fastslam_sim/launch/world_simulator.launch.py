"""The world simulator alone (a full ROS 2 install): robots and broker come from elsewhere.

    ros2 launch fastslam_sim world_simulator.launch.py scenario:=four_robots mode:=free_running

The launch ends when the simulator has sent its last step and exits.

A whole run (simulator, broker, one FastSLAM node per robot): fastslam_bringup's
multi_robot_fastslam.launch.py.
"""
from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue


def generate_launch_description():
    defaults = Path(get_package_share_directory('fastslam_sim'), 'config',
                    'world_simulator.yaml')
    simulator = Node(
        package='fastslam_sim', executable='world_simulator', name='world_simulator',
        output='screen', parameters=[str(defaults), {
            'scenario': LaunchConfiguration('scenario'),
            'mode': LaunchConfiguration('mode'),
            'seed': ParameterValue(LaunchConfiguration('seed'), value_type=int)}])
    return LaunchDescription([
        DeclareLaunchArgument('scenario', default_value='paper_two_robots',
                              description='Shipped scenario name or YAML path'),
        DeclareLaunchArgument('mode', default_value='synchronous',
                              description="synchronous (lockstep with the robots' status) | "
                                          'free_running (fixed rate)'),
        DeclareLaunchArgument('seed', default_value='-1',
                              description="Run seed; -1: the scenario's"),
        simulator,
        # The simulator exits after its last step: so does the launch.
        RegisterEventHandler(OnProcessExit(
            target_action=simulator,
            on_exit=[EmitEvent(event=Shutdown(reason='world_simulator finished'))])),
    ])
