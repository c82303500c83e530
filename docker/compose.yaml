# virtooair daemon + Prometheus + Grafana.   docker compose -f docker/compose.yaml up --build
# Host networking: the daemon keeps its loopback-only defaults (ZeroMQ 127.0.0.1:5556, metrics
# 127.0.0.1:9108), Unity on the same PC connects as usual, Prometheus (127.0.0.1:9090) and
# Grafana (http://127.0.0.1:3000, anonymous viewer) listen on loopback only.
# Camera / Vive access: see docker/README.md (uncomment the devices below).
services:
  virtooair:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: virtooair:latest
    network_mode: host
    ipc: host            # SteamVR's shared memory, when the openvr source is used
    restart: unless-stopped
    command: ["run"]     # e.g. ["run", "--source", "openvr", "--set", "camera.enabled=true"], or ["replay", "--loop"]
    # The device's group, so the image's user may open --device /dev/video0. "video" is the image's gid 44
    # (Debian's); a host whose video group has another gid: VIDEO_GID=$(stat -c %g /dev/video0) docker compose up
    group_add:
      - "${VIDEO_GID:-video}"
      # - plugdev        # hidraw nodes, when the host's udev rules use that group
    # devices:
    #   - /dev/video0:/dev/video0
    #   - /dev/hidraw0:/dev/hidraw0
    # volumes:
    #   - ${HOME}/.local/share/Steam:/home/virtooair/.local/share/Steam:ro
    #   - ${XDG_RUNTIME_DIR}:/run/user/1000
  prometheus:
    image: prom/prometheus:v2.53.0
    network_mode: host
    restart: unless-stopped
    command: ["--config.file=/etc/prometheus/prometheus.yml", "--web.listen-address=127.0.0.1:9090",
              "--storage.tsdb.retention.time=7d"]
    volumes:
      - ./prometheus.yml:/etc/prometheus/prometheus.yml:ro
    depends_on: [virtooair]
  grafana:
    image: grafana/grafana:11.1.0
    network_mode: host
    restart: unless-stopped
    environment:
      GF_SERVER_HTTP_ADDR: 127.0.0.1
      GF_AUTH_ANONYMOUS_ENABLED: "true"
      GF_AUTH_ANONYMOUS_ORG_ROLE: Viewer
      GF_DASHBOARDS_DEFAULT_HOME_DASHBOARD_PATH: /var/lib/grafana/dashboards/virtooair.json
    volumes:
      - ./grafana/provisioning:/etc/grafana/provisioning:ro
      - ./grafana/dashboards:/var/lib/grafana/dashboards:ro
    depends_on: [prometheus]
