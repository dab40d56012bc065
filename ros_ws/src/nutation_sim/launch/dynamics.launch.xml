<!-- Launch the dynamics node alone:
     ros2 launch nutation_sim dynamics.launch.xml params:=/path/to/case.yaml namespace:=sc1 -->
<launch>
  <arg name="namespace" default="" description="ROS namespace"/>
  <arg name="params" default="$(find-pkg-share nutation_sim)/config/spin_table.yaml"
       description="Parameter YAML file"/>
  <arg name="use_sim_time" default="false" description="Follow /clock"/>
  <node pkg="nutation_sim" exec="dynamics" name="dynamics" namespace="$(var namespace)"
        output="screen">
    <param from="$(var params)"/>
    <param name="use_sim_time" value="$(var use_sim_time)"/>
  </node>
</launch>
