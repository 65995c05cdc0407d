"""The simulated graph: sim, estimator, controller and (optionally) the recorder.

The same nodes and parameter files as ``config/sim_graph.yaml`` (``hasel_run``), as
a ROS 2 launch file::

    ros2 launch hasel_bringup sim.launch.py
    ros2 launch hasel_bringup sim.launch.py namespace:=rig2 estimator:=ekf record:=false
    ros2 launch hasel_bringup sim.launch.py use_sim_time:=true   # every node on the sim's clock

Arguments: ``namespace`` (every node and every relative topic under it, so two rigs
do not cross), ``use_sim_time``, ``estimator`` (``truth``: the sim's ground truth
relayed; ``ekf``: hasel_estimator on the measurements), ``record`` and ``bag_dir``.

Sim time. ``use_sim_time:=true`` makes the sim publish its time on the rig's own
``clock`` topic and every node of the rig take its ROS clock from it: stamps, timers,
the controller's and estimator's staleness ages and the recorder's bag times are then
the sim's time, one time base for the rig. It does NOT give lock-step, nor faster than
real time: the sim still runs at ``real_time_factor`` 1 (1 x real time, its timer on the
steady clock), does not wait for the controller, and a tick it runs late is late on the
clock too. Lock-step (the sim waits for each command; as fast as possible) is
``real_time_factor: 0`` in the sim's parameters (``hasel_run
hasel_bringup/config/sim_graph_fast.yaml``; docs/graph.md, "Time").

One clock per rig. rclpy's time source subscribes to the absolute ``/clock``; every node
here is started with the remap ``/clock:=clock``, which rcl resolves in the node's
namespace, so the sim of ``namespace:=rig2`` publishes ``/rig2/clock`` and only rig 2's
nodes read it (in the default namespace it is ``/clock``, as before). Two rigs with
``use_sim_time:=true`` side by side keep their own time
(tests/test_graph_two_namespaces.py).
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import EqualsSubstitution, LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

# rclpy's TimeSource reads the absolute /clock; relative, it is the rig's own clock
CLOCK_REMAP = [("/clock", "clock")]


def generate_launch_description():
    ns = LaunchConfiguration("namespace")
    sim_time = {"use_sim_time": ParameterValue(LaunchConfiguration("use_sim_time"), value_type=bool)}
    estimator = LaunchConfiguration("estimator")

    def config(pkg, name):
        return PathJoinSubstitution([FindPackageShare(pkg), "config", name])

    return LaunchDescription([
        DeclareLaunchArgument("namespace", default_value="", description="namespace of the rig"),
        DeclareLaunchArgument("use_sim_time", default_value="false",
                              description="every node on the sim's clock (<namespace>/clock); "
                                          "still 1x real time, not lock-step"),
        DeclareLaunchArgument("estimator", default_value="truth", choices=["truth", "ekf"],
                              description="truth: the sim's ground truth; ekf: hasel_estimator"),
        DeclareLaunchArgument("record", default_value="true", choices=["true", "false"],
                              description="record every topic to an MCAP bag"),
        DeclareLaunchArgument("bag_dir", default_value="out/bags",
                              description="folder of the recorder's bags"),
        Node(package="hasel_bringup", executable="hasel_recorder", name="hasel_recorder",
             namespace=ns, remappings=CLOCK_REMAP, output="screen",
             condition=IfCondition(LaunchConfiguration("record")),
             parameters=[{"output_dir": LaunchConfiguration("bag_dir")}, sim_time]),
        Node(package="hasel_sim", executable="hasel_sim", name="hasel_sim", namespace=ns,
             remappings=CLOCK_REMAP, output="screen", parameters=[config("hasel_sim", "sim.yaml"), sim_time]),
        Node(package="hasel_sim", executable="truth_estimator", name="truth_estimator",
             respawn=True, respawn_delay=1.0,  # safe: docs/driver.md, "Faults"
             namespace=ns, remappings=CLOCK_REMAP, output="screen", parameters=[sim_time],
             condition=IfCondition(EqualsSubstitution(estimator, "truth"))),
        Node(package="hasel_estimation", executable="hasel_estimator", name="hasel_estimator",
             respawn=True, respawn_delay=1.0,  # safe: docs/driver.md, "Faults"
             namespace=ns, remappings=CLOCK_REMAP, output="screen",
             parameters=[config("hasel_estimation", "estimator.yaml"), sim_time],
             condition=IfCondition(EqualsSubstitution(estimator, "ekf"))),
        Node(package="hasel_control", executable="hasel_controller", name="hasel_controller",
             respawn=True, respawn_delay=1.0,  # safe: docs/driver.md, "Faults"
             namespace=ns, remappings=CLOCK_REMAP, output="screen",
             parameters=[config("hasel_control", "controller.yaml"), sim_time]),
    ])
