"""Simulator + monitor + recorder, for full ROS 2 installs (`ros2 launch loco_vib loco_vib.launch.py`).

Arguments: namespace (default ''), params_file (default: the package's config/simulator.yaml),
record (true|false, default true), bag_dir (the bag directory to create, default 'bags/live'),
axles (default 0: one simulator node; N > 0: `loco-vib sim --axles N`, N axle simulators of one
locomotive in one process under <namespace>/axle1 ... /axleN, sharing the modal bases; the monitor
and recorder then stay in <namespace> and see no stream unless remapped). On
this PyPI-only machine there is no
`launch` package; run the three console scripts by hand instead (see README).
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition, UnlessCondition
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node


def generate_launch_description():
    share = get_package_share_directory('loco_vib')
    namespace = LaunchConfiguration('namespace')
    params_file = LaunchConfiguration('params_file')
    multi_axle = PythonExpression([LaunchConfiguration('axles'), ' > 0'])
    return LaunchDescription([
        DeclareLaunchArgument('namespace', default_value='', description='namespace of all three nodes'),
        DeclareLaunchArgument('params_file', default_value=os.path.join(share, 'config', 'simulator.yaml'),
                              description='ROS params file of the simulator'),
        DeclareLaunchArgument('record', default_value='true', description='start the MCAP recorder'),
        DeclareLaunchArgument('bag_dir', default_value='bags/live',
                              description='bag directory the recorder creates (must not exist yet)'),
        DeclareLaunchArgument('axles', default_value='0',
                              description='0: one simulator; N > 0: N axle simulators /axle1 ... /axleN in one process'),
        Node(package='loco_vib', executable='simulator', name='loco_vib_simulator', namespace=namespace,
             parameters=[params_file], output='screen', condition=UnlessCondition(multi_axle)),
        Node(package='loco_vib', executable='loco-vib',      # axle namespaces: <namespace>/axle<i>
             arguments=['sim', '--axles', LaunchConfiguration('axles'), '--namespace', namespace],
             parameters=[params_file], output='screen', condition=IfCondition(multi_axle)),
        # the settings for simulator data (README, Monitor): without a baseline a healthy simulated
        # bearing shows its N*f_cage lines as outer-race alarms
        Node(package='loco_vib', executable='monitor', name='loco_vib_monitor', namespace=namespace,
             parameters=[{'demod_band': 'resonance', 'baseline_windows': 10}], output='screen'),
        Node(package='loco_vib', executable='recorder', name='loco_vib_recorder', namespace=namespace,
             parameters=[{'output': LaunchConfiguration('bag_dir')}], output='screen',
             condition=IfCondition(LaunchConfiguration('record'))),
    ])
