"""The real rig: the driver (Trek 610E and laser behind a Modbus TCP DAQ), the EKF,
the controller and (optionally) the recorder; ``config/rig_graph.yaml`` as a launch file::

    ros2 launch hasel_bringup rig.launch.py daq_host:=192.0.2.10
    ros2 launch hasel_bringup rig.launch.py daq_host:=127.0.0.1 daq_port:=1502   # the emulator

The driver starts DISARMED: call ``<namespace>/hasel/output/arm`` once the rig is
ready. The estimator is always hasel_estimator (the truth stand-in needs the sim).

Sim time. A real rig runs on wall time: nothing here publishes a clock, so with
``use_sim_time:=true`` every node waits at time 0 until something (a bag played into
the rig's namespace) publishes the rig's ``clock``. Each node is started with the remap
``/clock:=clock`` (rclpy's time source reads the absolute ``/clock``; the relative name
resolves in the node's namespace), as in sim.launch.py: a rig only ever reads its own
``<namespace>/clock``.
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

# rclpy's TimeSource reads the absolute /clock; relative, it is the rig's own clock
CLOCK_REMAP = [("/clock", "clock")]


def generate_launch_description():
    ns = LaunchConfiguration("namespace")
    sim_time = {"use_sim_time": ParameterValue(LaunchConfiguration("use_sim_time"), value_type=bool)}

    def config(pkg, name):
        return PathJoinSubstitution([FindPackageShare(pkg), "config", name])

    return LaunchDescription([
        DeclareLaunchArgument("namespace", default_value="", description="namespace of the rig"),
        DeclareLaunchArgument("use_sim_time", default_value="false",
                              description="a real rig runs on wall time; true waits for <namespace>/clock"),
        DeclareLaunchArgument("record", default_value="true", choices=["true", "false"],
                              description="record every topic to an MCAP bag"),
        DeclareLaunchArgument("bag_dir", default_value="out/bags",
                              description="folder of the recorder's bags"),
        DeclareLaunchArgument("daq_host", default_value="",
                              description="the DAQ's address ('' = the host of the DAQ YAML)"),
        DeclareLaunchArgument("daq_port", default_value="0",
                              description="the DAQ's Modbus TCP port (0 = the DAQ YAML's, 502)"),
        Node(package="hasel_bringup", executable="hasel_recorder", name="hasel_recorder",
             namespace=ns, remappings=CLOCK_REMAP, output="screen",
             condition=IfCondition(LaunchConfiguration("record")),
             parameters=[{"output_dir": LaunchConfiguration("bag_dir")}, sim_time]),
        Node(package="hasel_driver", executable="hasel_driver", name="hasel_driver", namespace=ns,
             remappings=CLOCK_REMAP, output="screen",
             parameters=[config("hasel_driver", "driver.yaml"), sim_time,
                         {"daq_host": LaunchConfiguration("daq_host"),
                          "daq_port": ParameterValue(LaunchConfiguration("daq_port"), value_type=int)}]),
        Node(package="hasel_estimation", executable="hasel_estimator", name="hasel_estimator",
             respawn=True, respawn_delay=1.0,  # safe: docs/driver.md, "Faults"
             namespace=ns, remappings=CLOCK_REMAP, output="screen",
             parameters=[config("hasel_estimation", "estimator.yaml"), sim_time]),
        Node(package="hasel_control", executable="hasel_controller", name="hasel_controller",
             respawn=True, respawn_delay=1.0,  # safe: docs/driver.md, "Faults"
             namespace=ns, remappings=CLOCK_REMAP, output="screen",
             parameters=[config("hasel_control", "controller.yaml"), sim_time]),
    ])
