<!-- One spacecraft of a fleet (fleet.launch.xml includes it once per vehicle), /sc<index>:
     its dynamics and estimator, or with effector:=true the damper on a built-in host
     and the estimator on the host's imu. Vehicle 1 with clock:=internal owns /clock;
     every other vehicle follows it. Started alone it adds a vehicle to a running fleet:
     ros2 launch nutation_sim fleet_vehicle.launch.xml index:=4 -->
<launch>
  <arg name="index" default="1" description="The vehicle, /sc&lt;index&gt; [1]"/>
  <arg name="clock" default="internal" description="internal or external"/>
  <arg name="effector" default="false" description="Damper effector on a host"/>
  <arg name="params" default="$(find-pkg-share nutation_sim)/config/spin_table.yaml"
       description="Common parameter YAML file"/>
  <arg name="fleet" default="$(find-pkg-share nutation_sim)/config/fleet.yaml"
       description="Per-vehicle parameter YAML file (/sc2/dynamics: sections)"/>
  <arg name="time_scale" default="1.0" description="Simulation s per wall s"/>
  <arg name="step" default="0.001" description="Hosts' lockstep step [s]"/>
  <arg name="duration" default="0.0" description="Hosts' run [s]; 0 = no end"/>
  <arg name="spacing" default="1.0" description="Vehicles apart in the 3D view [m]"/>
  <arg name="record" default="false" description="Record a bag"/>

  <!-- Numbers are given as floats: time_scale:=2 must not arrive as an integer. -->
  <group>
    <let name="owner" value="$(eval '\'$(var clock)\' == \'internal\' and $(var index) == 1')"/>
    <let name="clock_mode" value="$(eval '\'publish\' if $(var owner) else \'external\'')"/>
    <let name="waits" value="$(eval '2 if \'$(var record)\' == \'true\' else 1')"/>
    <let name="y" value="$(eval 'float(($(var index) - 1) * $(var spacing))')"/>
    <push-ros-namespace namespace="sc$(var index)"/>

    <node pkg="nutation_sim" exec="dynamics" name="dynamics" output="screen"
          unless="$(var effector)">
      <param from="$(var params)"/>
      <param from="$(var fleet)"/>
      <param name="clock_mode" value="$(var clock_mode)"/>
      <param name="use_sim_time" value="$(eval 'not $(var owner)')"/>
      <param name="time_scale" value="$(eval 'float($(var time_scale))')"/>
      <param name="wait_for_subscribers" value="$(var waits)"/>
      <param name="max_steps_per_tick" value="50"/>  <!-- MAX_BURST of fleet.launch.py -->
      <param name="visualization.position" value="[0.0, $(var y), 0.0]"/>
    </node>
    <node pkg="nutation_sim" exec="estimator" name="estimator" output="screen"
          unless="$(var effector)">
      <param from="$(var params)"/>
      <param from="$(var fleet)"/>
      <param name="use_sim_time" value="true"/>
    </node>

    <node pkg="nutation_sim" exec="host" name="host" output="screen" if="$(var effector)">
      <param from="$(var params)"/>
      <param from="$(var fleet)"/>
      <param name="clock_mode" value="$(var clock_mode)"/>
      <param name="step" value="$(eval 'float($(var step))')"/>
      <param name="duration" value="$(eval 'float($(var duration))')"/>
      <param name="wait_for_subscribers" value="$(var waits)"/>
      <param name="visualization.position" value="[0.0, $(var y), 0.0]"/>
    </node>
    <node pkg="nutation_sim" exec="damper" name="damper" output="screen" if="$(var effector)">
      <param from="$(var params)"/>
      <param from="$(var fleet)"/>
      <param name="use_sim_time" value="true"/>
    </node>
    <node pkg="nutation_sim" exec="estimator" name="estimator" output="screen"
          if="$(var effector)">
      <param from="$(var params)"/>
      <param from="$(var fleet)"/>
      <param name="use_sim_time" value="true"/>
      <param name="input" value="imu"/>
    </node>
  </group>
</launch>
