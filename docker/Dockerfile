# virtooair daemon image: `make image` (docker build, else buildah bud --format docker), or
# `docker build -f docker/Dockerfile -t virtooair .` from the repository root.
# No Docker engine runs on the project's machines: this file is linted in `make test` (hadolint); it was
# built with buildah and run with podman by hand (issue 30).

# The full image has gcc: the hot path's C library (virtooair.native) is compiled here.
FROM python:3.11-bookworm AS build
WORKDIR /src
COPY daemon/ daemon/
RUN pip wheel --no-cache-dir --wheel-dir /wheels ./daemon \
    && PYTHONPATH=daemon python -m virtooair.native.build

FROM python:3.11-slim-bookworm
LABEL org.opencontainers.image.title="virtooair" \
      org.opencontainers.image.description="Real-time full-body SMPL avatar tracking daemon (Vive + webcam)" \
      org.opencontainers.image.licenses="Apache-2.0"
# Non-root; in the video group so --device /dev/video0 can be opened (when the host's video gid is
# Debian's 44; else --group-add <the device's gid>).
RUN groupadd --system --gid 10001 virtooair \
    && useradd --system --uid 10001 --gid virtooair --groups video --create-home virtooair
COPY --from=build /wheels /wheels
RUN pip install --no-cache-dir /wheels/*.whl && rm -rf /wheels
# Same sources, same hash: the installed package finds the library built above (mode 0755: built by
# root, loaded by 10001; the dockerignore keeps a host-built one out of the build stage).
COPY --from=build /src/daemon/virtooair/native/_lib/ /usr/local/lib/python3.11/site-packages/virtooair/native/_lib/
# The ONNX models (upper-body IK, BlazePose) and their model cards travel with the image.
COPY models/*.onnx models/*.md /opt/virtooair/models/
COPY LICENSE NOTICE /opt/virtooair/
ENV VIRTOOAIR_MODELS=/opt/virtooair/models \
    PYTHONUNBUFFERED=1
# The uid alone: with "uid:gid" Docker and podman apply no supplementary group, so not video.
USER 10001
WORKDIR /home/virtooair
# 5556 ZeroMQ pose stream, 9108 Prometheus /metrics (both loopback by default: use host networking).
EXPOSE 5556 9108
HEALTHCHECK --interval=15s --timeout=5s --start-period=30s --retries=3 \
    CMD ["python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:9108/metrics', timeout=4)"]
ENTRYPOINT ["virtooair"]
CMD ["run"]
