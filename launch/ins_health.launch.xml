<?xml version="1.0"?>
<!-- The ins_health node.
     ros2 launch ins_health ins_health.launch.xml params_file:=my_ins.yaml namespace:=/rig
     The default parameters file is the installed config/ins_health.yaml: its error model,
     coupled, needs the unit's latitude (position_topic or site_latitude_deg), so give a
     file of your own that sets one of them (`ins-health params > my_ins.yaml`).
     launch/ins_health.launch.py declares the same arguments (a test compares them). -->
<launch>
  <arg name="params_file" default="$(find-pkg-share ins_health)/config/ins_health.yaml"
       description="ROS 2 parameters file of the node (every parameter: ins-health params)"/>
  <arg name="namespace" default="" description="Namespace of the node and of its relative topics"/>
  <arg name="node_name" default="ins_health"
       description="Node name (also the prefix of its /diagnostics status names)"/>
  <arg name="use_sim_time" default="false" description="Take the time from /clock (true) or the system clock"/>
  <arg name="log_level" default="info" description="Log level: debug, info, warn, error or fatal"/>

  <node pkg="ins_health" exec="ins_health" name="$(var node_name)" namespace="$(var namespace)"
        output="screen" ros_args="--log-level $(var log_level)">
    <param from="$(var params_file)"/>
    <param name="use_sim_time" value="$(var use_sim_time)"/>
  </node>
</launch>
