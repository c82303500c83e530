# Scrapes the virtooair daemon every second (compose.yaml runs everything on the host network,
# so the daemon's loopback-only /metrics is reachable and nothing is exposed to the LAN).
global:
  scrape_interval: 1s
  evaluation_interval: 5s
scrape_configs:
  - job_name: virtooair
    static_configs:
      - targets: ["127.0.0.1:9108"]
