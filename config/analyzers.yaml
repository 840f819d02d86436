# diagnostic_aggregator configuration for ins_health's /diagnostics.
#
# Run:  ros2 run diagnostic_aggregator aggregator_node --ros-args --params-file config/analyzers.yaml
# and open rqt_robot_monitor, which reads /diagnostics_agg. The statuses are named
# "<node name>: <task>" (diagnostic_updater's convention); this file is for a node named
# ins_health: for a node started with -r __node:=other, replace the prefix.
# The aggregator combines the statuses as the node's own "overall" status does (the
# worst level; STALE counts as ERROR unless every status is STALE).
# A test (src/io/pipeline.rs, analyzers_yaml_matches_the_published_names) parses this
# file and matches it against the names the node publishes.
analyzers:
  ros__parameters:
    path: Aggregated
    ins_health:
      type: diagnostic_aggregator/GenericAnalyzer
      path: INS health
      find_and_remove_prefix: ["ins_health: "]
      expected: ["ins_health: east channel", "ins_health: north channel", "ins_health: inputs", "ins_health: overall"]
      timeout: 5.0
