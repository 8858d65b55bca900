<?xml version="1.0"?>
<!-- The whole walker: simulator, controller and analyzer (recorder), each its own process,
     all reading one parameter file (the `/**:` walker block plus each node's own block).

       ros2 launch bslip_ros walker.launch.xml
       ros2 launch bslip_ros walker.launch.xml params_file:=/path/to/circle.yaml

     The same three nodes in one process, without launch: bslip-bringup with the same
     parameter file (what `make run` does; README.md). -->
<launch>
  <arg name="params_file" default="$(find-pkg-share bslip_ros)/config/walker.yaml"
       description="walker parameter file (config/walker.yaml, circle.yaml, wo.yaml or your own)"/>

  <node pkg="bslip_ros" exec="simulator" name="bslip_simulator" output="screen">
    <param from="$(var params_file)"/>
  </node>
  <node pkg="bslip_ros" exec="controller" name="bslip_controller" output="screen">
    <param from="$(var params_file)"/>
  </node>
  <node pkg="bslip_ros" exec="analyzer" name="bslip_analyzer" output="screen">
    <param from="$(var params_file)"/>
  </node>
</launch>
