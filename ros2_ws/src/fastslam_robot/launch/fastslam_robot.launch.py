"""One robot's FastSLAM node in its namespace (a full ROS 2 install).

    ros2 launch fastslam_robot fastslam_robot.launch.py robot:=robot1 num_particles:=500
"""
from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue


def generate_launch_description():
    defaults = Path(get_package_share_directory('fastslam_robot'), 'config', 'fastslam_robot.yaml')
    return LaunchDescription([
        DeclareLaunchArgument('robot', default_value='robot1',
                              description="Robot name: the node's namespace, /<robot>/..."),
        DeclareLaunchArgument('num_particles', default_value='100',
                              description='Particles of the filter (num_particles)'),
        DeclareLaunchArgument('fusion_enabled', default_value='true',
                              description='true: share landmark estimates with the broker and '
                                          'apply its fused map; false: map alone'),
        DeclareLaunchArgument('use_sim_time', default_value='true',
                              description='true: follow /clock (simulator, bag player); false: '
                                          'wall time (a real robot)'),
        Node(package='fastslam_robot', executable='fastslam_node', name='fastslam',
             namespace=LaunchConfiguration('robot'), output='screen',
             parameters=[str(defaults), {
                 'num_particles': ParameterValue(LaunchConfiguration('num_particles'),
                                                 value_type=int),
                 'fusion_enabled': ParameterValue(LaunchConfiguration('fusion_enabled'),
                                                  value_type=bool),
                 'use_sim_time': ParameterValue(LaunchConfiguration('use_sim_time'),
                                                value_type=bool)}]),
    ])
