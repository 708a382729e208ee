"""Launch the bench graph as ``hydrobench run`` starts it (needs launch and launch_ros).

    ros2 launch hydrobench bench.launch.py scenario:=/path/to/scenario.yaml \
        output:=bags/run1 mode:=lockstep

Arguments: ``scenario`` (default: the installed open_loop_step.yaml), ``output`` (bag
directory, must not exist), ``mode`` ('lockstep' or 'realtime'), ``external_controller``
('true': start no controller, your own closes the loop), ``record`` ('false': no recorder).
The node parameters come from ``hydrobench.nodes.graph.plan``, the same plan as ``hydrobench run``;
the launch shuts down when the plant has finished the scenario (the plant waits for the
recorder to have the last tick first).
"""

from __future__ import annotations

import os

from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchContext, LaunchDescription

NODE_ORDER = ('recorder', 'controller', 'signal', 'plant')


def _default_scenario() -> str:
    from ament_index_python.packages import get_package_share_directory

    share = get_package_share_directory('hydrobench')
    return os.path.join(share, 'config', 'scenarios', 'open_loop_step.yaml')


def _nodes(context: LaunchContext) -> list:
    from hydrobench.config.scenario import load_scenario
    from hydrobench.nodes.graph import plan

    def arg(name: str) -> str:
        return LaunchConfiguration(name).perform(context)

    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    scenario = load_scenario(arg('scenario'))
    params = plan(
        scenario,
        arg('output'),
        arg('mode'),
        external_controller=arg('external_controller').lower() == 'true',
        record=arg('record').lower() == 'true',
    )
    actions = {
        name: Node(package='hydrobench', executable=name, name=name, output='screen',
                   parameters=[params[name]])
        for name in NODE_ORDER
        if name in params
    }
    stop_at_end = RegisterEventHandler(
        OnProcessExit(target_action=actions['plant'],
                      on_exit=[EmitEvent(event=Shutdown(reason='scenario done'))]))
    return [*actions.values(), stop_at_end]


def generate_launch_description() -> LaunchDescription:
    """The bench graph for one scenario."""
    return LaunchDescription([
        DeclareLaunchArgument('scenario', default_value=_default_scenario(),
                              description='scenario YAML file'),
        DeclareLaunchArgument('output', default_value='bags/launch',
                              description='bag directory to write (must not exist)'),
        DeclareLaunchArgument('mode', default_value='lockstep',
                              description="'lockstep' or 'realtime'"),
        DeclareLaunchArgument('external_controller', default_value='false',
                              description='true: start no controller'),
        DeclareLaunchArgument('record', default_value='true',
                              description='false: start no recorder'),
        OpaqueFunction(function=_nodes),
    ])
