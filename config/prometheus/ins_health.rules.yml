# The alerts of docs/metrics.md. Each has a unit test in ins_health.rules.test.yml:
#   promtool test rules config/prometheus/ins_health.rules.test.yml
#
# Levels are aggregated by (hardware_id, channel) so an alert names the unit, not the
# scrape address, and one unit scraped twice (two Prometheus jobs) alerts once.
groups:
  - name: ins_health
    rules:
      - alert: InsHealthWarn
        # A WARN that clears within 2 min is noise at fleet level; the node's own
        # diagnostics still show it.
        expr: max by (hardware_id, channel) (ins_health_level) == 1
        for: 2m
        labels:
          severity: warning
        annotations:
          summary: "{{ $labels.hardware_id }}: channel {{ $labels.channel }} at WARN for 2 min"
          description: >-
            Unit {{ $labels.hardware_id }}, channel {{ $labels.channel }}: level
            {{ $value }} (1 = WARN) for more than 2 min. See ins_health_flag for the
            test that raised it.

      - alert: InsHealthError
        expr: max by (hardware_id, channel) (ins_health_level) == 2
        for: 0m
        labels:
          severity: critical
        annotations:
          summary: "{{ $labels.hardware_id }}: channel {{ $labels.channel }} at ERROR"
          description: >-
            Unit {{ $labels.hardware_id }}, channel {{ $labels.channel }}: level
            {{ $value }} (2 = ERROR): no model explains the innovations; do not trust
            the outputs. See ins_health_flag.

      - alert: InsHealthStale
        # Two ways to be stale:
        # - the node says a channel is STALE (decided at its tick, between states);
        # - the node is scraped (up == 1) but published no state for 1 min. The
        #   "offset 1m" term waits until the series is a minute old, so a node just
        #   started (or back after a failed scrape, whose staleness marker ends the
        #   series) gets its first minute; "resets" skips a window in which the node
        #   restarted between two scrapes (its counter fell back to 0).
        # The second part has no channel label: the annotations say which case it is.
        expr: |
          max by (hardware_id, channel) (ins_health_level) == 3
          or
          max by (hardware_id) (
              (increase(ins_health_states_total[1m]) == 0)
            and on (job, instance) (up == 1)
            and (ins_health_states_total offset 1m)
            unless (resets(ins_health_states_total[1m]) > 0)
          )
        for: 0m
        labels:
          severity: warning
        annotations:
          summary: "{{ $labels.hardware_id }}: {{ if $labels.channel }}channel {{ $labels.channel }} STALE{{ else }}no state for 1 min{{ end }}"
          description: >-
            {{ if $labels.channel }}Unit {{ $labels.hardware_id }}, channel
            {{ $labels.channel }}: level {{ $value }} (3 = STALE), no aid update for
            aid_timeout: check the aid and INS topics.{{ else }}Unit
            {{ $labels.hardware_id }} answers its scrapes but published no state in
            the last minute (increase {{ $value }}).{{ end }}

      - alert: InsHealthDriftModelChanged
        expr: max by (hardware_id, channel) (ins_health_unit_drift_model_changed) == 1
        for: 0m
        labels:
          severity: warning
        annotations:
          summary: "{{ $labels.hardware_id }}: channel {{ $labels.channel }} drift model changed"
          description: >-
            Unit {{ $labels.hardware_id }}, channel {{ $labels.channel }}: the ledger's
            trend test over its flights says the gyro-drift model changed
            (ins_health_unit_drift_model_changed = {{ $value }}); compare
            ins_health_unit_trend_statistic with its threshold.

      - alert: InsHealthNodeDown
        # up has no hardware_id: take it from the node's last build_info (topk keeps
        # one series per target, so a unit renamed on the same address cannot make
        # the join fail). A target never seen up still alerts, without hardware_id.
        expr: |
          (up{job="ins_health"} == 0)
            * on (job, instance) group_left (hardware_id)
              topk by (job, instance) (1, last_over_time(ins_health_build_info{job="ins_health"}[1d]))
          or on (job, instance)
          up{job="ins_health"} == 0
        for: 1m
        labels:
          severity: critical
        annotations:
          summary: "{{ if $labels.hardware_id }}{{ $labels.hardware_id }}{{ else }}{{ $labels.instance }}{{ end }}: node down"
          description: >-
            The scrape of {{ $labels.instance }} (unit
            {{ if $labels.hardware_id }}{{ $labels.hardware_id }}{{ else }}unknown{{ end }})
            has failed for 1 min (up = {{ $value }}).
