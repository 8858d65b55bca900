<?xml version="1.0"?>
<!-- Simulator and analyzer (recorder) only: the leg placement comes from YOUR controller,
     started separately, e.g. a copy of bslip_ros/nodes/controller.py:

       ros2 launch bslip_ros external_controller.launch.xml
       ros2 run my_pkg my_controller   (with the same parameter file)

     The parameter file must set the simulator's `leg_placement: external` (config/walker.yaml
     does, with `lockstep: true`: the simulator waits at every touchdown for the command). -->
<launch>
  <arg name="params_file" default="$(find-pkg-share bslip_ros)/config/walker.yaml"
       description="walker parameter file; its bslip_simulator block needs leg_placement: external"/>
  <arg name="namespace" default=""
       description="namespace of this walker's nodes and topics ('' = the root namespace)"/>
  <arg name="output_dir" default="bags"
       description="the analyzer's bag directory (a params file's output_dir wins)"/>
  <arg name="managed" default="false"
       description="true: simulator and analyzer start as lifecycle nodes (unconfigured)"/>

  <node pkg="bslip_ros" exec="simulator" name="bslip_simulator" namespace="$(var namespace)"
        output="screen">
    <param name="managed" value="$(var managed)"/>
    <param from="$(var params_file)"/>
  </node>
  <node pkg="bslip_ros" exec="analyzer" name="bslip_analyzer" namespace="$(var namespace)"
        output="screen">
    <param name="managed" value="$(var managed)"/>
    <param name="output_dir" value="$(var output_dir)"/>
    <param from="$(var params_file)"/>
  </node>
</launch>
