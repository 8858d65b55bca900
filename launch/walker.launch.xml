<?xml version="1.0"?>
<!-- The whole walker: simulator, controller and analyzer (recorder), each its own process,
     all reading one parameter file (the `/**:` walker block plus each node's own block,
     keyed `/**/bslip_simulator:` etc. so that they apply in any namespace).

       ros2 launch bslip_ros walker.launch.xml
       ros2 launch bslip_ros walker.launch.xml params_file:=/path/to/circle.yaml
       ros2 launch bslip_ros walker.launch.xml namespace:=robot1 output_dir:=bags/robot1
       ros2 launch bslip_ros walker.launch.xml managed:=true   (lifecycle: you configure and
                                                                activate simulator + analyzer)

     In a namespace every topic of the walker is under it, its clock too (<ns>/clock: the
     executables remap /clock:=clock), while diagnostics go to the absolute /diagnostics with
     hardware_id = the namespace (docs/nodes.md "Several walkers"). Two walkers side by side:
     two_walkers.launch.xml. The same three nodes in one process, without launch:
     bslip-bringup with the same parameter file (what `make run` does; README.md). -->
<launch>
  <arg name="params_file" default="$(find-pkg-share bslip_ros)/config/walker.yaml"
       description="walker parameter file (config/walker.yaml, circle.yaml, wo.yaml or your own)"/>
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
  <node pkg="bslip_ros" exec="controller" name="bslip_controller" namespace="$(var namespace)"
        output="screen">
    <param from="$(var params_file)"/>
  </node>
  <node pkg="bslip_ros" exec="analyzer" name="bslip_analyzer" namespace="$(var namespace)"
        output="screen">
    <param name="managed" value="$(var managed)"/>
    <param name="output_dir" value="$(var output_dir)"/>
    <param from="$(var params_file)"/>
  </node>
</launch>
