"""The simulated graph: sim, estimator, controller and (optionally) the recorder.

The same nodes and parameter files as ``config/sim_graph.yaml`` (``hasel_run``), as
a ROS 2 launch file::

    ros2 launch hasel_bringup sim.launch.py
    ros2 launch hasel_bringup sim.launch.py namespace:=rig2 estimator:=ekf record:=false
    ros2 launch hasel_bringup sim.launch.py use_sim_time:=true   # lock-step, the sim owns /clock

Arguments: ``namespace`` (every node and every relative topic under it, so two rigs
do not cross), ``use_sim_time``, ``estimator`` (``truth``: the sim's ground truth
relayed; ``ekf``: hasel_estimator on the measurements), ``record`` and ``bag_dir``.
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import EqualsSubstitution, LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare


def generate_launch_description():
    ns = LaunchConfiguration("namespace")
    sim_time = {"use_sim_time": ParameterValue(LaunchConfiguration("use_sim_time"), value_type=bool)}
    estimator = LaunchConfiguration("estimator")

    def config(pkg, name):
        return PathJoinSubstitution([FindPackageShare(pkg), "config", name])

    return LaunchDescription([
        DeclareLaunchArgument("namespace", default_value="", description="namespace of the rig"),
        DeclareLaunchArgument("use_sim_time", default_value="false",
                              description="lock-step on the sim's /clock"),
        DeclareLaunchArgument("estimator", default_value="truth", choices=["truth", "ekf"],
                              description="truth: the sim's ground truth; ekf: hasel_estimator"),
        DeclareLaunchArgument("record", default_value="true", choices=["true", "false"],
                              description="record every topic to an MCAP bag"),
        DeclareLaunchArgument("bag_dir", default_value="out/bags",
                              description="folder of the recorder's bags"),
        Node(package="hasel_bringup", executable="hasel_recorder", name="hasel_recorder",
             namespace=ns, output="screen", condition=IfCondition(LaunchConfiguration("record")),
             parameters=[{"output_dir": LaunchConfiguration("bag_dir")}, sim_time]),
        Node(package="hasel_sim", executable="hasel_sim", name="hasel_sim", namespace=ns,
             output="screen", parameters=[config("hasel_sim", "sim.yaml"), sim_time]),
        Node(package="hasel_sim", executable="truth_estimator", name="truth_estimator",
             respawn=True, respawn_delay=1.0,  # safe: docs/driver.md, "Faults"
             namespace=ns, output="screen", parameters=[sim_time],
             condition=IfCondition(EqualsSubstitution(estimator, "truth"))),
        Node(package="hasel_estimation", executable="hasel_estimator", name="hasel_estimator",
             respawn=True, respawn_delay=1.0,  # safe: docs/driver.md, "Faults"
             namespace=ns, output="screen",
             parameters=[config("hasel_estimation", "estimator.yaml"), sim_time],
             condition=IfCondition(EqualsSubstitution(estimator, "ekf"))),
        Node(package="hasel_control", executable="hasel_controller", name="hasel_controller",
             respawn=True, respawn_delay=1.0,  # safe: docs/driver.md, "Faults"
             namespace=ns, output="screen",
             parameters=[config("hasel_control", "controller.yaml"), sim_time]),
    ])
