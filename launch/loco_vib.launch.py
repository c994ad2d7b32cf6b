"""Simulator + monitor + recorder, for full ROS 2 installs (`ros2 launch loco_vib loco_vib.launch.py`).

Arguments: namespace (default ''), params_file (default: the package's config/simulator.yaml),
record (true|false, default true), bag_dir (the bag directory to create, default 'bags/live'). On
this PyPI-only machine there is no
`launch` package; run the three console scripts by hand instead (see README).
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    share = get_package_share_directory('loco_vib')
    namespace = LaunchConfiguration('namespace')
    params_file = LaunchConfiguration('params_file')
    return LaunchDescription([
        DeclareLaunchArgument('namespace', default_value='', description='namespace of all three nodes'),
        DeclareLaunchArgument('params_file', default_value=os.path.join(share, 'config', 'simulator.yaml'),
                              description='ROS params file of the simulator'),
        DeclareLaunchArgument('record', default_value='true', description='start the MCAP recorder'),
        DeclareLaunchArgument('bag_dir', default_value='bags/live',
                              description='bag directory the recorder creates (must not exist yet)'),
        Node(package='loco_vib', executable='simulator', name='loco_vib_simulator', namespace=namespace,
             parameters=[params_file], output='screen'),
        Node(package='loco_vib', executable='monitor', name='loco_vib_monitor', namespace=namespace,
             output='screen'),
        Node(package='loco_vib', executable='recorder', name='loco_vib_recorder', namespace=namespace,
             parameters=[{'output': LaunchConfiguration('bag_dir')}], output='screen',
             condition=IfCondition(LaunchConfiguration('record'))),
    ])
