# Unit tests of ins_health.rules.yml:
#   promtool test rules config/prometheus/ins_health.rules.test.yml
# Every alert is tested firing (labels and annotations as sent) and not firing where a
# naive rule would. Series are sampled every 15 s, as the shipped scrape interval.
rule_files:
  - ins_health.rules.yml

evaluation_interval: 15s

tests:
  # InsHealthWarn: WARN for more than 2 min fires; WARN for 1 min, or ERROR, does not.
  - interval: 15s
    input_series:
      # east: OK at 0 s, WARN from 15 s on
      - series: 'ins_health_level{job="ins_health",instance="127.0.0.1:9464",hardware_id="unit-17",channel="east"}'
        values: '0 1x20'
      # north: WARN for 1 min only (60 s .. 120 s), then OK
      - series: 'ins_health_level{job="ins_health",instance="127.0.0.1:9464",hardware_id="unit-17",channel="north"}'
        values: '0x3 1x4 0x14'
      # another unit at ERROR all along: InsHealthError's, not this alert's
      - series: 'ins_health_level{job="ins_health",instance="10.0.0.18:9464",hardware_id="unit-18",channel="east"}'
        values: '2x20'
    alert_rule_test:
      # pending since 15 s, not yet 2 min
      - eval_time: 2m
        alertname: InsHealthWarn
        exp_alerts: []
      - eval_time: 2m15s
        alertname: InsHealthWarn
        exp_alerts:
          - exp_labels:
              severity: warning
              hardware_id: unit-17
              channel: east
            exp_annotations:
              summary: "unit-17: channel east at WARN for 2 min"
              description: "Unit unit-17, channel east: level 1 (1 = WARN) for more than 2 min. See ins_health_flag for the test that raised it."
      # north was at WARN for 1 min only: still only east
      - eval_time: 5m
        alertname: InsHealthWarn
        exp_alerts:
          - exp_labels:
              severity: warning
              hardware_id: unit-17
              channel: east
            exp_annotations:
              summary: "unit-17: channel east at WARN for 2 min"
              description: "Unit unit-17, channel east: level 1 (1 = WARN) for more than 2 min. See ins_health_flag for the test that raised it."

  # InsHealthError: at once, gone with the level; WARN and STALE are not ERROR.
  - interval: 15s
    input_series:
      - series: 'ins_health_level{job="ins_health",instance="127.0.0.1:9464",hardware_id="unit-17",channel="north"}'
        values: '0 1 2 2 0 3 3'
      # the same unit scraped by a second job: one alert per unit and channel
      - series: 'ins_health_level{job="ins_health_backup",instance="127.0.0.1:9464",hardware_id="unit-17",channel="north"}'
        values: '0 1 2 2 0 3 3'
    alert_rule_test:
      - eval_time: 15s
        alertname: InsHealthError
        exp_alerts: []
      - eval_time: 30s
        alertname: InsHealthError
        exp_alerts:
          - exp_labels:
              severity: critical
              hardware_id: unit-17
              channel: north
            exp_annotations:
              summary: "unit-17: channel north at ERROR"
              description: "Unit unit-17, channel north: level 2 (2 = ERROR): no model explains the innovations; do not trust the outputs. See ins_health_flag."
      - eval_time: 1m
        alertname: InsHealthError
        exp_alerts: []
      - eval_time: 1m30s
        alertname: InsHealthError
        exp_alerts: []

  # InsHealthStale, first way: the node says a channel is STALE.
  - interval: 15s
    input_series:
      - series: 'ins_health_level{job="ins_health",instance="127.0.0.1:9464",hardware_id="unit-17",channel="east"}'
        values: '0 0 3 3 0'
      - series: 'ins_health_level{job="ins_health",instance="127.0.0.1:9464",hardware_id="unit-17",channel="north"}'
        values: '0x4'
      # states keep coming: the second way stays quiet
      - series: 'ins_health_states_total{job="ins_health",instance="127.0.0.1:9464",hardware_id="unit-17"}'
        values: '100+15x4'
      - series: 'up{job="ins_health",instance="127.0.0.1:9464"}'
        values: '1x4'
    alert_rule_test:
      - eval_time: 15s
        alertname: InsHealthStale
        exp_alerts: []
      - eval_time: 30s
        alertname: InsHealthStale
        exp_alerts:
          - exp_labels:
              severity: warning
              hardware_id: unit-17
              channel: east
            exp_annotations:
              summary: "unit-17: channel east STALE"
              description: "Unit unit-17, channel east: level 3 (3 = STALE), no aid update for aid_timeout: check the aid and INS topics."
      - eval_time: 1m
        alertname: InsHealthStale
        exp_alerts: []

  # InsHealthStale, second way: scraped, but no state for 1 min. unit-17 publishes until
  # 2 min, then stops; unit-18 publishes all along; unit-19 has just started (first
  # scrape at 3 min) and publishes nothing yet.
  - interval: 15s
    input_series:
      - series: 'ins_health_states_total{job="ins_health",instance="127.0.0.1:9464",hardware_id="unit-17"}'
        values: '0+15x8 120x16'
      - series: 'up{job="ins_health",instance="127.0.0.1:9464"}'
        values: '1x24'
      - series: 'ins_health_states_total{job="ins_health",instance="10.0.0.18:9464",hardware_id="unit-18"}'
        values: '0+15x24'
      - series: 'up{job="ins_health",instance="10.0.0.18:9464"}'
        values: '1x24'
      - series: 'ins_health_states_total{job="ins_health",instance="10.0.0.19:9464",hardware_id="unit-19"}'
        values: '_x12 0x11'
      - series: 'up{job="ins_health",instance="10.0.0.19:9464"}'
        values: '_x12 1x11'
    alert_rule_test:
      # unit-17's last state came between 1m45s and 2 min: 45 s without one
      - eval_time: 2m45s
        alertname: InsHealthStale
        exp_alerts: []
      # unit-19: up for 45 s, no state yet: its first minute is not over
      - eval_time: 3m45s
        alertname: InsHealthStale
        exp_alerts:
          - exp_labels:
              severity: warning
              hardware_id: unit-17
            exp_annotations:
              summary: "unit-17: no state for 1 min"
              description: "Unit unit-17 answers its scrapes but published no state in the last minute (increase 0)."
      # unit-19: a minute up without a state
      - eval_time: 4m
        alertname: InsHealthStale
        exp_alerts:
          - exp_labels:
              severity: warning
              hardware_id: unit-17
            exp_annotations:
              summary: "unit-17: no state for 1 min"
              description: "Unit unit-17 answers its scrapes but published no state in the last minute (increase 0)."
          - exp_labels:
              severity: warning
              hardware_id: unit-19
            exp_annotations:
              summary: "unit-19: no state for 1 min"
              description: "Unit unit-19 answers its scrapes but published no state in the last minute (increase 0)."

  # InsHealthStale does not fire for a node that is down (InsHealthNodeDown does), nor
  # for one that restarted between two scrapes until it has had a minute of its own.
  - interval: 15s
    input_series:
      # down from 1m15s: its series end with a staleness marker, as Prometheus writes
      - series: 'ins_health_states_total{job="ins_health",instance="127.0.0.1:9464",hardware_id="unit-17"}'
        values: '0+15x4 stale'
      - series: 'up{job="ins_health",instance="127.0.0.1:9464"}'
        values: '1x4 0x12'
      # no state after 1 min, down from 1m45s: at 2 min its last minute of samples is
      # flat, but the node is not up
      - series: 'ins_health_states_total{job="ins_health",instance="10.0.0.20:9464",hardware_id="unit-20"}'
        values: '0+15x4 60x2 stale'
      - series: 'up{job="ins_health",instance="10.0.0.20:9464"}'
        values: '1x6 0x10'
      # restarted just before 2 min (counter back to 0), no state since
      - series: 'ins_health_states_total{job="ins_health",instance="10.0.0.18:9464",hardware_id="unit-18"}'
        values: '0+15x7 0x12'
      - series: 'up{job="ins_health",instance="10.0.0.18:9464"}'
        values: '1x19'
    alert_rule_test:
      - eval_time: 1m30s
        alertname: InsHealthStale
        exp_alerts: []
      - eval_time: 2m
        alertname: InsHealthStale
        exp_alerts: []
      # the window still holds the sample before the restart: increase() counts the
      # fall to 0 as no increase, resets() sees the restart
      - eval_time: 2m45s
        alertname: InsHealthStale
        exp_alerts: []
      # a minute after the restart without a state: now it is stale
      - eval_time: 3m
        alertname: InsHealthStale
        exp_alerts:
          - exp_labels:
              severity: warning
              hardware_id: unit-18
            exp_annotations:
              summary: "unit-18: no state for 1 min"
              description: "Unit unit-18 answers its scrapes but published no state in the last minute (increase 0)."

  # InsHealthDriftModelChanged: the ledger's verdict, at once, per channel.
  - interval: 15s
    input_series:
      - series: 'ins_health_unit_drift_model_changed{job="ins_health",instance="127.0.0.1:9464",hardware_id="unit-17",channel="east"}'
        values: '0 0 1 1'
      - series: 'ins_health_unit_drift_model_changed{job="ins_health",instance="127.0.0.1:9464",hardware_id="unit-17",channel="north"}'
        values: '0 0 0 0'
    alert_rule_test:
      - eval_time: 15s
        alertname: InsHealthDriftModelChanged
        exp_alerts: []
      - eval_time: 30s
        alertname: InsHealthDriftModelChanged
        exp_alerts:
          - exp_labels:
              severity: warning
              hardware_id: unit-17
              channel: east
            exp_annotations:
              summary: "unit-17: channel east drift model changed"
              description: "Unit unit-17, channel east: the ledger's trend test over its flights says the gyro-drift model changed (ins_health_unit_drift_model_changed = 1); compare ins_health_unit_trend_statistic with its threshold."

  # InsHealthNodeDown: a failed scrape for 1 min; hardware_id from the last build_info.
  - interval: 15s
    input_series:
      # scraped until 1 min, failing from 1m15s
      - series: 'up{job="ins_health",instance="127.0.0.1:9464"}'
        values: '1x4 0x12'
      - series: 'ins_health_build_info{job="ins_health",instance="127.0.0.1:9464",hardware_id="unit-17",version="0.1.0",error_model="coupled"}'
        values: '1x4 stale'
      # a target that has never answered: alerts too, named by its address
      - series: 'up{job="ins_health",instance="10.0.0.18:9464"}'
        values: '0x16'
      # down for 30 s only, then back
      - series: 'up{job="ins_health",instance="10.0.0.19:9464"}'
        values: '1x4 0 0 1x10'
      - series: 'ins_health_build_info{job="ins_health",instance="10.0.0.19:9464",hardware_id="unit-19",version="0.1.0",error_model="paper"}'
        values: '1x4 stale _ 1x10'
    alert_rule_test:
      - eval_time: 2m
        alertname: InsHealthNodeDown
        exp_alerts:
          - exp_labels:
              severity: critical
              job: ins_health
              instance: "10.0.0.18:9464"
            exp_annotations:
              summary: "10.0.0.18:9464: node down"
              description: "The scrape of 10.0.0.18:9464 (unit unknown) has failed for 1 min (up = 0)."
      - eval_time: 2m15s
        alertname: InsHealthNodeDown
        exp_alerts:
          - exp_labels:
              severity: critical
              job: ins_health
              instance: "127.0.0.1:9464"
              hardware_id: unit-17
            exp_annotations:
              summary: "unit-17: node down"
              description: "The scrape of 127.0.0.1:9464 (unit unit-17) has failed for 1 min (up = 0)."
          - exp_labels:
              severity: critical
              job: ins_health
              instance: "10.0.0.18:9464"
            exp_annotations:
              summary: "10.0.0.18:9464: node down"
              description: "The scrape of 10.0.0.18:9464 (unit unknown) has failed for 1 min (up = 0)."
