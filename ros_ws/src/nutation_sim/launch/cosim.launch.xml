<!-- Co-simulation: the damper as an effector in a host's rigid body, in lockstep
     (the same as cosim.launch.py; nutation-sim cosim also compares the bag):
     ros2 launch nutation_sim cosim.launch.xml host:=builtin record:=true bag:=/tmp/cosim1 -->
<launch>
  <arg name="namespace" default="" description="ROS namespace"/>
  <arg name="params" default="$(find-pkg-share nutation_sim)/config/spin_table.yaml"
       description="Parameter YAML file"/>
  <arg name="host" default="builtin" description="Host: builtin or basilisk"/>
  <arg name="step" default="0.001" description="Lockstep step [s]"/>
  <arg name="duration" default="8.0" description="Simulated time [s]; 0 = no end"/>
  <arg name="body_mass" default="20.0" description="Hub mass [kg]"/>
  <arg name="coupling" default="predictor" description="predictor or zoh"/>
  <arg name="record" default="false" description="Record a bag"/>
  <arg name="bag" default="cosim_run" description="Bag directory to write"/>
  <node pkg="nutation_sim" exec="damper" name="damper" namespace="$(var namespace)" output="screen">
    <param from="$(var params)"/>
    <param name="coupling" value="$(var coupling)"/>
    <param name="use_sim_time" value="true"/>
  </node>
  <node pkg="nutation_sim" exec="host" name="host" namespace="$(var namespace)" output="screen"
        if="$(eval '\'$(var host)\' == \'builtin\'')">
    <param from="$(var params)"/>
    <param name="step" value="$(var step)" type="float"/>
    <param name="duration" value="$(var duration)" type="float"/>
    <param name="body.mass" value="$(var body_mass)" type="float"/>
    <param name="wait_for_subscribers" value="$(eval '1 if \'$(var record)\' == \'true\' else 0')"/>
  </node>
  <node pkg="nutation_sim" exec="basilisk_host" name="basilisk_host" namespace="$(var namespace)"
        output="screen" if="$(eval '\'$(var host)\' == \'basilisk\'')">
    <param from="$(var params)"/>
    <param name="step" value="$(var step)" type="float"/>
    <param name="duration" value="$(var duration)" type="float"/>
    <param name="body.mass" value="$(var body_mass)" type="float"/>
    <param name="wait_for_subscribers" value="$(eval '1 if \'$(var record)\' == \'true\' else 0')"/>
  </node>
  <node pkg="nutation_sim" exec="recorder" name="recorder" namespace="$(var namespace)" output="screen"
        if="$(var record)">
    <param from="$(var params)"/>
    <param name="use_sim_time" value="true"/>
    <param name="output" value="$(var bag)"/>
    <param name="topics" value="[imu, slider_state, body_motion, damper_wrench, decay_prediction]"/>
  </node>
</launch>
