<!-- The simulated graph (sim.launch.py) in launch XML:
       ros2 launch hasel_bringup sim.launch.xml namespace:=rig2 estimator:=ekf
     use_sim_time:=true puts every node on the sim's clock, the rig's own <namespace>/clock
     (each node remaps rclpy's absolute /clock to the relative clock); the sim still runs at
     1x real time: not lock-step (that is real_time_factor 0; see sim.launch.py). -->
<launch>
  <arg name="namespace" default="" description="namespace of the rig"/>
  <arg name="use_sim_time" default="false" description="every node on the sim's clock (namespace/clock); still 1x real time, not lock-step"/>
  <arg name="estimator" default="truth" description="truth: the sim's ground truth; ekf: hasel_estimator"/>
  <arg name="record" default="true" description="record every topic to an MCAP bag"/>
  <arg name="bag_dir" default="out/bags" description="folder of the recorder's bags"/>

  <node pkg="hasel_bringup" exec="hasel_recorder" name="hasel_recorder" namespace="$(var namespace)"
        output="screen" if="$(var record)">
    <remap from="/clock" to="clock"/>
    <param name="output_dir" value="$(var bag_dir)"/>
    <param name="use_sim_time" value="$(var use_sim_time)"/>
  </node>
  <node pkg="hasel_sim" exec="hasel_sim" name="hasel_sim" namespace="$(var namespace)" output="screen">
    <remap from="/clock" to="clock"/>
    <param from="$(find-pkg-share hasel_sim)/config/sim.yaml"/>
    <param name="use_sim_time" value="$(var use_sim_time)"/>
  </node>
  <node pkg="hasel_sim" exec="truth_estimator" name="truth_estimator" namespace="$(var namespace)"
        output="screen" respawn="true" respawn_delay="1.0" if="$(eval '\'$(var estimator)\' == \'truth\'')">
    <remap from="/clock" to="clock"/>
    <param name="use_sim_time" value="$(var use_sim_time)"/>
  </node>
  <node pkg="hasel_estimation" exec="hasel_estimator" name="hasel_estimator" namespace="$(var namespace)"
        output="screen" respawn="true" respawn_delay="1.0" if="$(eval '\'$(var estimator)\' == \'ekf\'')">
    <remap from="/clock" to="clock"/>
    <param from="$(find-pkg-share hasel_estimation)/config/estimator.yaml"/>
    <param name="use_sim_time" value="$(var use_sim_time)"/>
  </node>
  <node pkg="hasel_control" exec="hasel_controller" name="hasel_controller" namespace="$(var namespace)"
        output="screen" respawn="true" respawn_delay="1.0">
    <remap from="/clock" to="clock"/>
    <param from="$(find-pkg-share hasel_control)/config/controller.yaml"/>
    <param name="use_sim_time" value="$(var use_sim_time)"/>
  </node>
</launch>
