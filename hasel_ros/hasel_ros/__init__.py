"""hasel_ros: the graph's one contract.

Every node, the recorder, the bag readers, the main job and the benchmarks take
from here what two processes of the graph must agree on:

* :mod:`hasel_ros.names` -- topic and service names (relative, so that a
  namespace isolates a rig) and their types; the absolute default names for
  tools outside a node. Imports no ROS.
* :mod:`hasel_ros.qos` -- publisher/subscriber QoS pairs per topic.
* :mod:`hasel_ros.stamps` -- stamp conversions. Imports no ROS.
* :mod:`hasel_ros.params` -- parameter declaration from one table format.
* :mod:`hasel_ros.spin` -- ``start_node``/``spin``/``run``: one ``main()`` shape.
* :mod:`hasel_ros.wire` -- raw-CDR readers of the hot messages. Imports no ROS.

This ``__init__`` imports nothing, so the ROS-free modules can be used where
rclpy is absent (the identification package reads bags without ROS).
"""
