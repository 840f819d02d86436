# Prometheus for ins-health nodes: scrapes each node's /metrics and evaluates the
# alerts of ins_health.rules.yml (docs/metrics.md).
#
#   prometheus --config.file=config/prometheus/prometheus.yml
#
# Prometheus resolves rule_files relative to this file's directory, so it runs from
# any working directory.

global:
  # 15 s suits a fleet; the end-to-end test scrapes every 1 s. The rules' windows
  # (increase over 1m) need at least two scrapes in a minute, so stay at or below 30 s.
  scrape_interval: 15s
  evaluation_interval: 15s

rule_files:
  - ins_health.rules.yml

scrape_configs:
  - job_name: ins_health
    metrics_path: /metrics
    # The node answers OpenMetrics to Prometheus's Accept header on its own.
    static_configs:
      # One target per node (its metrics_address:metrics_port). Every series a node
      # sends already carries hardware_id (the node's parameter), so more units need
      # only more targets here, no relabelling:
      #   - targets: ['127.0.0.1:9464', '10.0.0.17:9464', '10.0.0.18:9464']
      - targets: ['127.0.0.1:9464']
