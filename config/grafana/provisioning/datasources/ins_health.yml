# The Prometheus of config/prometheus/prometheus.yml. The uid is the one every panel of
# config/grafana/ins_health.json names, so the dashboard needs no datasource variable.
apiVersion: 1

datasources:
  - name: Prometheus
    uid: prometheus
    type: prometheus
    access: proxy
    url: http://127.0.0.1:9090
    isDefault: true
    editable: false
    jsonData:
      # Prometheus's default interval of the shipped config: $__rate_interval and
      # the query step never go below one scrape.
      timeInterval: 15s
