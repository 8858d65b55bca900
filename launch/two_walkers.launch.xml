<?xml version="1.0"?>
<!-- Two walkers side by side on one domain, each its own simulator, controller and analyzer
     (and bag, under bags/<namespace>), its own settings and its own clock (<ns>/clock):

       ros2 launch bslip_ros two_walkers.launch.xml
       ros2 launch bslip_ros two_walkers.launch.xml walker2_params:=/path/to/wo.yaml

     robot1 walks config/walker.yaml (straight), robot2 config/circle.yaml (a circle of
     r ~ 11.6 m). Topics: /robot1/odom, /robot2/odom, ...; clocks /robot1/clock,
     /robot2/clock; diagnostics on /diagnostics with hardware_id /robot1, /robot2
     (docs/nodes.md "Several walkers"). -->
<launch>
  <arg name="walker1_params" default="$(find-pkg-share bslip_ros)/config/walker.yaml"
       description="parameter file of the first walker (namespace robot1)"/>
  <arg name="walker2_params" default="$(find-pkg-share bslip_ros)/config/circle.yaml"
       description="parameter file of the second walker (namespace robot2)"/>
  <arg name="managed" default="false"
       description="true: both walkers' simulators and analyzers start as lifecycle nodes"/>

  <include file="$(find-pkg-share bslip_ros)/launch/walker.launch.xml">
    <arg name="params_file" value="$(var walker1_params)"/>
    <arg name="namespace" value="robot1"/>
    <arg name="output_dir" value="bags/robot1"/>
    <arg name="managed" value="$(var managed)"/>
  </include>
  <include file="$(find-pkg-share bslip_ros)/launch/walker.launch.xml">
    <arg name="params_file" value="$(var walker2_params)"/>
    <arg name="namespace" value="robot2"/>
    <arg name="output_dir" value="bags/robot2"/>
    <arg name="managed" value="$(var managed)"/>
  </include>
</launch>
