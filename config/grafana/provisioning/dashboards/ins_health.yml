# Loads config/grafana/ins_health.json. Grafana expands environment variables in
# provisioning files, so no path of one machine is written here: set
# INS_HEALTH_GRAFANA_DASHBOARDS to the repository's config/grafana directory (absolute),
# e.g. from the repository root:
#   GF_PATHS_PROVISIONING="$PWD/config/grafana/provisioning" \
#   INS_HEALTH_GRAFANA_DASHBOARDS="$PWD/config/grafana" \
#     grafana server --homepath /usr/share/grafana
# (GF_PATHS_PROVISIONING is Grafana's own override of [paths] provisioning.)
apiVersion: 1

providers:
  - name: ins-health
    type: file
    folder: ins-health
    disableDeletion: false
    # The repository's file is the source: edits made in Grafana are not kept.
    allowUiUpdates: false
    updateIntervalSeconds: 30
    options:
      # A directory: Grafana loads every *.json in it (only ins_health.json here;
      # the provisioning/ subdirectory holds YAML only).
      path: ${INS_HEALTH_GRAFANA_DASHBOARDS}
      foldersFromFilesStructure: false
