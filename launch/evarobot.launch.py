"""Launch the Evarobot graph (plant, controller, estimator, trajectory, recorder) with config/evarobot.yaml.

    ros2 launch evarobot_lowlevel evarobot.launch.py namespace:=robot1 mode:=lockstep bag:=/tmp/run1

Every node reads the shipped parameter file (`/**: ros__parameters:`), so the live graph and
`evarobot sim` share one set of values. lockstep runs every node on the plant's /clock.
"""

from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = 'evarobot_lowlevel'
EXECUTABLES = ('plant_node', 'controller_node', 'estimator_node', 'trajectory_node', 'recorder_node')


def _nodes(context, *args, **kwargs):
    namespace = LaunchConfiguration('namespace').perform(context)
    mode = LaunchConfiguration('mode').perform(context)
    params_file = LaunchConfiguration('params_file').perform(context)
    bag = LaunchConfiguration('bag').perform(context)
    lockstep = mode == 'lockstep'
    common = [params_file, {'use_sim_time': lockstep}]
    extra = {
        'plant_node': {'mode': mode, 'wait_for_subscribers': 3 + (1 if bag else 0)},
        'controller_node': {'sync_cmd_vel': lockstep},
        'recorder_node': {'bag_path': bag},
    }
    return [
        Node(package=PACKAGE, executable=exe, namespace=namespace, output='screen',
             parameters=[*common, extra.get(exe, {})])
        for exe in EXECUTABLES if exe != 'recorder_node' or bag
    ]


def generate_launch_description() -> LaunchDescription:
    """Arguments: namespace, mode (lockstep|realtime), params_file, bag (empty = no recorder)."""
    default_params = str(Path(get_package_share_directory(PACKAGE)) / 'config' / 'evarobot.yaml')
    return LaunchDescription([
        DeclareLaunchArgument('namespace', default_value='', description='robot namespace'),
        DeclareLaunchArgument('mode', default_value='lockstep', description='lockstep or realtime'),
        DeclareLaunchArgument('params_file', default_value=default_params, description='ROS 2 parameter file'),
        DeclareLaunchArgument('bag', default_value='', description='bag folder to record (empty = none)'),
        OpaqueFunction(function=_nodes),
    ])
