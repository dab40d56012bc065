<!-- Launch the whole suite (dynamics publishing /clock, estimator, optional recorder):
     ros2 launch nutation_sim suite.launch.xml params:=case.yaml record:=true bag:=/tmp/run1 -->
<launch>
  <arg name="namespace" default="" description="ROS namespace"/>
  <arg name="params" default="$(find-pkg-share nutation_sim)/config/spin_table.yaml"
       description="Parameter YAML file"/>
  <arg name="time_scale" default="1.0" description="Simulation s per wall s"/>
  <arg name="record" default="false" description="Record a bag"/>
  <arg name="bag" default="nutation_run" description="Bag directory to write"/>
  <node pkg="nutation_sim" exec="dynamics" name="dynamics" namespace="$(var namespace)" output="screen">
    <param from="$(var params)"/>
    <param name="clock_mode" value="publish"/>
    <param name="time_scale" value="$(var time_scale)"/>
  </node>
  <node pkg="nutation_sim" exec="estimator" name="estimator" namespace="$(var namespace)" output="screen">
    <param from="$(var params)"/>
    <param name="use_sim_time" value="true"/>
  </node>
  <node pkg="nutation_sim" exec="recorder" name="recorder" namespace="$(var namespace)" output="screen"
        if="$(var record)">
    <param from="$(var params)"/>
    <param name="use_sim_time" value="true"/>
    <param name="output" value="$(var bag)"/>
  </node>
</launch>
