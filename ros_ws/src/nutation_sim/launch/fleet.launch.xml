<!-- A fleet of spacecraft in one graph, on one clock (the same as fleet.launch.py):
     ros2 launch nutation_sim fleet.launch.xml vehicles:=3 record:=true bag:=/tmp/fleet1

     /sc1 .. /scN, each with its dynamics and estimator (effector:=true: the damper on a
     built-in host instead of dynamics, the estimator on the host's imu).
     clock:=internal: /sc1 owns /clock (its dynamics in clock_mode "publish", or its
     host), every other vehicle follows it (clock_mode "external": integrated exactly
     to each tick); clock:=external: a host simulation in the graph owns /clock and
     every vehicle follows it. Parameters: params:= (common), then fleet:=
     (per-vehicle sections such as /sc2/dynamics: or /sc2/*:), then what this file sets.
     record:=true: one recorder at the root namespace records every vehicle.

     XML has no loop: this file includes fleet_vehicle.launch.xml once per vehicle, up
     to 9 (fleet.launch.py has no limit). -->
<launch>
  <arg name="vehicles" default="3" description="Spacecraft [1]"/>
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
  <arg name="bag" default="fleet_run" description="Bag directory to write"/>

  <group if="$(eval 'not 1 &lt;= $(var vehicles) &lt;= 9')">
    <log message="vehicles:=$(var vehicles): expected a whole number from 1 to 9 (fleet.launch.py takes any number)"/>
    <shutdown reason="vehicles:=$(var vehicles) out of range"/>
  </group>
  <group if="$(eval '1 &lt;= $(var vehicles) &lt;= 9')">
    <include file="$(find-pkg-share nutation_sim)/launch/fleet_vehicle.launch.xml">
      <arg name="index" value="1"/>
    </include>
  </group>
  <group if="$(eval '2 &lt;= $(var vehicles) &lt;= 9')">
    <include file="$(find-pkg-share nutation_sim)/launch/fleet_vehicle.launch.xml">
      <arg name="index" value="2"/>
    </include>
  </group>
  <group if="$(eval '3 &lt;= $(var vehicles) &lt;= 9')">
    <include file="$(find-pkg-share nutation_sim)/launch/fleet_vehicle.launch.xml">
      <arg name="index" value="3"/>
    </include>
  </group>
  <group if="$(eval '4 &lt;= $(var vehicles) &lt;= 9')">
    <include file="$(find-pkg-share nutation_sim)/launch/fleet_vehicle.launch.xml">
      <arg name="index" value="4"/>
    </include>
  </group>
  <group if="$(eval '5 &lt;= $(var vehicles) &lt;= 9')">
    <include file="$(find-pkg-share nutation_sim)/launch/fleet_vehicle.launch.xml">
      <arg name="index" value="5"/>
    </include>
  </group>
  <group if="$(eval '6 &lt;= $(var vehicles) &lt;= 9')">
    <include file="$(find-pkg-share nutation_sim)/launch/fleet_vehicle.launch.xml">
      <arg name="index" value="6"/>
    </include>
  </group>
  <group if="$(eval '7 &lt;= $(var vehicles) &lt;= 9')">
    <include file="$(find-pkg-share nutation_sim)/launch/fleet_vehicle.launch.xml">
      <arg name="index" value="7"/>
    </include>
  </group>
  <group if="$(eval '8 &lt;= $(var vehicles) &lt;= 9')">
    <include file="$(find-pkg-share nutation_sim)/launch/fleet_vehicle.launch.xml">
      <arg name="index" value="8"/>
    </include>
  </group>
  <group if="$(eval '9 &lt;= $(var vehicles) &lt;= 9')">
    <include file="$(find-pkg-share nutation_sim)/launch/fleet_vehicle.launch.xml">
      <arg name="index" value="9"/>
    </include>
  </group>

  <node pkg="nutation_sim" exec="recorder" name="recorder" output="screen"
        if="$(var record)">
    <param from="$(var params)"/>
    <param name="use_sim_time" value="true"/>
    <param name="output" value="$(var bag)"/>
    <param name="regex"
           value="^/sc[0-9]+/(damper_state|imu|decay_prediction|decay_estimate|external_torque|slider_state)$"/>
  </node>
</launch>
