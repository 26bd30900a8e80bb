"""A whole simulated run: world simulator, one FastSLAM node per robot, the landmark broker.

    ros2 launch fastslam_bringup multi_robot_fastslam.launch.py scenario:=paper_two_robots \
        strategy:=covariance_intersection num_particles:=100 mode:=synchronous seed:=7

Record it alongside with `ros2 bag record -s mcap -a` (or the project's bag_recorder).
The robots are read from the scenario file, so any scenario works. The nodes get the
parameters that run_scenario gives them for the same seed, particles, strategy and mode.
"""
from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from fastslam_sim.core.scenario import load_scenario, robot_filter_seed, shipped_scenario_path
from fastslam_bringup.stepping import robot_stepping_parameters
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def share(package, *parts):
    return str(Path(get_package_share_directory(package), *parts))


def nodes_for(context):
    chosen = LaunchConfiguration('scenario').perform(context)
    path = chosen if chosen.endswith(('.yaml', '.yml')) else shipped_scenario_path(chosen)
    scenario = load_scenario(path)
    robots = scenario.robot_names
    synchronous = LaunchConfiguration('mode').perform(context) == 'synchronous'
    fusion = LaunchConfiguration('strategy').perform(context) != 'none'
    seed = LaunchConfiguration('seed').perform(context)
    seed = int(seed) if seed else scenario.seed
    nodes = [Node(package='fastslam_sim', executable='world_simulator', output='screen',
                  parameters=[share('fastslam_sim', 'config', 'world_simulator.yaml'), {
                      'scenario': str(path), 'mode': LaunchConfiguration('mode').perform(context),
                      'seed': seed}])]
    if fusion:
        nodes.append(Node(
            package='landmark_broker', executable='landmark_broker', output='screen',
            parameters=[share('landmark_broker', 'config', 'landmark_broker.yaml'), {
                'strategy': LaunchConfiguration('strategy').perform(context),
                'synchronous': synchronous, 'allowed_robots': list(robots),
                'use_sim_time': True}]))
    for index, robot in enumerate(robots):
        nodes.append(Node(
            package='fastslam_robot', executable='fastslam_node', name='fastslam',
            namespace=robot, output='screen',
            parameters=[share('fastslam_robot', 'config', 'fastslam_robot.yaml'), {
                **scenario.filter_noise_parameters(),
                'num_particles': int(LaunchConfiguration('num_particles').perform(context)),
                'seed': robot_filter_seed(seed, index), 'use_sim_time': True,
                'fusion_mode': LaunchConfiguration('fusion_mode').perform(context),
                **robot_stepping_parameters(synchronous, fusion)}]))
    return nodes


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument('scenario', default_value='paper_two_robots',
                              description='Shipped scenario name or YAML path'),
        DeclareLaunchArgument('strategy', default_value='covariance_intersection',
                              description='none | mean | inverse_covariance | '
                                          'covariance_intersection'),
        DeclareLaunchArgument('fusion_mode', default_value='joint_correction',
                              description='How robots apply fused estimates: '
                                          'joint_correction | information_update | replace'),
        DeclareLaunchArgument('num_particles', default_value='100'),
        DeclareLaunchArgument('seed', default_value='',
                              description="Run seed, as run_scenario --seed; empty: the "
                                          "scenario's"),
        DeclareLaunchArgument('mode', default_value='synchronous',
                              description='synchronous | free_running'),
        OpaqueFunction(function=nodes_for),
    ])
