<?xml version="1.0"?>
<!-- The ins_health node and a diagnostic_aggregator that groups its /diagnostics as
     config/analyzers.yaml says (read /diagnostics_agg with rqt_robot_monitor).
     ros2 launch ins_health ins_health_aggregated.launch.xml params_file:=my_ins.yaml
     config/analyzers.yaml expects the node name ins_health: with another node_name,
     give an analyzers file of your own (analyzers_file). -->
<launch>
  <arg name="params_file" default="$(find-pkg-share ins_health)/config/ins_health.yaml"
       description="ROS 2 parameters file of the node (every parameter: ins-health params)"/>
  <arg name="namespace" default="" description="Namespace of the node and of its relative topics"/>
  <arg name="node_name" default="ins_health"
       description="Node name (also the prefix of its /diagnostics status names)"/>
  <arg name="use_sim_time" default="false" description="Take the time from /clock (true) or the system clock"/>
  <arg name="log_level" default="info" description="Log level: debug, info, warn, error or fatal"/>
  <arg name="analyzers_file" default="$(find-pkg-share ins_health)/config/analyzers.yaml"
       description="diagnostic_aggregator parameters (analyzers) for the node's statuses"/>

  <include file="$(find-pkg-share ins_health)/launch/ins_health.launch.xml">
    <let name="params_file" value="$(var params_file)"/>
    <let name="namespace" value="$(var namespace)"/>
    <let name="node_name" value="$(var node_name)"/>
    <let name="use_sim_time" value="$(var use_sim_time)"/>
    <let name="log_level" value="$(var log_level)"/>
  </include>
  <!-- aggregator_node's parameters are those of the node named analyzers. -->
  <node pkg="diagnostic_aggregator" exec="aggregator_node" name="analyzers" output="screen">
    <param from="$(var analyzers_file)"/>
    <param name="use_sim_time" value="$(var use_sim_time)"/>
  </node>
</launch>
