"""Launch the Evarobot graph (plant, controller, estimator, trajectory, recorder) with config/evarobot.yaml.

    ros2 launch evarobot_lowlevel evarobot.launch.py namespace:=robot1 mode:=realtime bag:=/tmp/run1
    ros2 launch evarobot_lowlevel evarobot.launch.py mode:=realtime trajectory:=none   # drive it by hand

Every node reads the shipped parameter file (the core parameters under `/**`; docs/parameters.md), so the live graph and `evarobot sim` share one set of values. lockstep and realtime run every node on the plant's /clock
(use_sim_time); realtime paces the plant at real_time_factor. trajectory:=none starts no trajectory
node: the robot starts at rest and follows cmd_vel (TwistStamped) and cmd_vel_unstamped (Twist).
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
    factor = float(LaunchConfiguration('real_time_factor').perform(context))
    by_hand = LaunchConfiguration('trajectory').perform(context) == 'none'
    sim_time = mode != 'async'
    common = [params_file, {'use_sim_time': sim_time}]
    if by_hand:  # at rest where the line starts (a line at 0 m/s), as `evarobot run --trajectory none`
        common.append({'trajectory.kind': 'line', 'trajectory.speed_mps': 0.0})
    extra = {
        'plant_node': {'mode': mode, 'real_time_factor': factor,
                       'wait_for_subscribers': (2 if by_hand else 3) + (1 if bag else 0)},
        'controller_node': {'sync_cmd_vel': sim_time and not by_hand},
        'recorder_node': {'bag_path': bag},
    }
    skip = {'recorder_node'} if not bag else set()
    if by_hand:
        skip.add('trajectory_node')
    return [
        Node(package=PACKAGE, executable=exe, namespace=namespace, output='screen',
             parameters=[*common, extra.get(exe, {})])
        for exe in EXECUTABLES if exe not in skip
    ]


def generate_launch_description() -> LaunchDescription:
    """Arguments: namespace, mode, real_time_factor, trajectory (none: by hand), params_file, bag."""
    default_params = str(Path(get_package_share_directory(PACKAGE)) / 'config' / 'evarobot.yaml')
    return LaunchDescription([
        DeclareLaunchArgument('namespace', default_value='', description='robot namespace'),
        DeclareLaunchArgument('mode', default_value='lockstep', description='lockstep, realtime or async'),
        DeclareLaunchArgument('real_time_factor', default_value='1.0', description='realtime: sim s per wall s'),
        DeclareLaunchArgument('trajectory', default_value='', description='none: no trajectory node (teleop); '
                              'otherwise the parameter file\'s trajectory'),
        DeclareLaunchArgument('params_file', default_value=default_params, description='ROS 2 parameter file'),
        DeclareLaunchArgument('bag', default_value='', description='bag folder to record (empty = none)'),
        OpaqueFunction(function=_nodes),
    ])
