apiVersion: 1
providers:
  - name: virtooair
    folder: virtooair
    type: file
    disableDeletion: true
    options:
      path: /var/lib/grafana/dashboards
