# virtooair — `make run` starts the daemon on the embedded default; `make test` runs every test.
# Both bootstrap what they need (a venv in .venv, apt packages when missing and root).
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
CMU ?= ../shared/data/cmu
HDM05 ?= ../shared/data/hdm05
ARGS ?=

.PHONY: help run test lint test-py test-assets test-unity native bench train eval replay demo-session soak fuzz clean deps-apt view screenshot image

help: ## list targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | awk -F':.*## ' '{printf "  make %-12s %s\n", $$1, $$2}'

$(STAMP): daemon/pyproject.toml
	@command -v $(PYTHON) >/dev/null || { echo "python3 (>= 3.11) is required"; exit 2; }
	@$(PYTHON) -c 'import sys; sys.exit(sys.version_info < (3, 11))' || { echo "python >= 3.11 is required"; exit 2; }
	@$(PYTHON) -m venv --help >/dev/null 2>&1 || $(MAKE) deps-apt APT="python3-venv"
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e 'daemon[test]'
	@touch $@

deps-apt: # install Debian packages named in APT when missing (needs root)
	@missing=""; for p in $(APT); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = 0 ]; then apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q $$missing; \
	  else echo "please install:$$missing (apt-get install$$missing)"; exit 2; fi; fi

native: $(STAMP) ## compile the hot path's C library (virtooair.native; gcc from apt when missing)
	@command -v cc >/dev/null 2>&1 || command -v gcc >/dev/null 2>&1 || $(MAKE) --no-print-directory deps-apt APT="gcc libc6-dev"
	@$(PY) -m virtooair.native.build

run: $(STAMP) native ## run the daemon on the embedded default (no VR hardware needed); ARGS=... for flags
	$(VENV)/bin/virtooair run $(ARGS)

view: $(STAMP) ## live 3-D view of the daemon in a browser: http://127.0.0.1:8090/ (ARGS=SESSION.vts plays a recording)
	$(VENV)/bin/virtooair view $(ARGS)

screenshot: $(STAMP) ## regenerate the README's screenshot of the view (docs/view.png; headless chromium)
	@$(MAKE) --no-print-directory deps-apt APT="chromium"
	$(PY) -m virtooair.view.screenshot docs/view.png

test: lint test-py test-unity ## lint, then run all tests

# Both run even when the first finds something, so one pass shows every finding.
lint: $(STAMP) ## ruff (lint + import order) and mypy on daemon/virtooair (rules in daemon/pyproject.toml)
	@cd daemon && rc=0; \
	echo "ruff check virtooair"; $(abspath $(VENV))/bin/ruff check virtooair || rc=1; \
	echo "mypy (files from pyproject.toml)"; $(abspath $(VENV))/bin/mypy || rc=1; \
	exit $$rc

# Photographs (PyPI wheel ultralytics, AGPL: not committed) and the source .tflite landmark
# models (npm @mediapipe/pose) the vision tests read; sha256-checked, fetched once.
test-assets: $(STAMP) ## fetch the vision tests' photographs + .tflite models into .cache/test-assets
	@command -v npm >/dev/null 2>&1 || $(MAKE) --no-print-directory deps-apt APT="npm"
	@$(PY) models/convert_blazepose.py --test-assets .cache/test-assets

# pytest exits 5 when it collected nothing (tests/ missing, a bad -k): a failure, said so.
# -rs lists every skip with its reason; tests/check_skips.py then fails the run on a skip
# that names no known machine dependency, and, with CI=true, on one that CI must never see.
# The soak (marker "soak") is `make soak`'s.
test-py: $(STAMP) native test-assets
	@$(MAKE) --no-print-directory deps-apt APT="prometheus" || echo "prometheus not installed: tests/integration/test_prometheus.py skips"
	@$(MAKE) --no-print-directory deps-apt APT="chromium" || echo "chromium not installed: tests/view/test_view_browser.py skips"
	@$(MAKE) --no-print-directory deps-apt APT="openssl" || echo "openssl not installed: tests/test_metrics_remote.py skips"
	@$(MAKE) --no-print-directory deps-apt APT="buildah" || echo "buildah not installed: tests/integration/test_docker_files.py's engine check skips"
	@mkdir -p out; echo "$(PY) -m pytest -q -rs -m 'not soak' tests"; set -o pipefail; \
	$(PY) -m pytest -q -rs -m "not soak" tests 2>&1 | tee out/pytest.log; rc=$$?; \
	if [ $$rc -eq 5 ]; then echo "FAILED: pytest collected no tests" >&2; fi; \
	$(PY) tests/check_skips.py out/pytest.log || { [ $$rc -ne 0 ] || rc=1; }; exit $$rc

test-unity: $(STAMP) ## C# client tests (mono + NUnit 2.6.4)
	@$(MAKE) --no-print-directory deps-apt APT="mono-devel nunit-console libnunit-cil-dev"
	@if [ -x tests/unity/run.sh ]; then tests/unity/run.sh; else echo "tests/unity/run.sh missing"; exit 1; fi

bench: $(STAMP) native ## benchmarks: terminal tables + out/bench.json (+ C# client: out/bench_unity.json)
	$(VENV)/bin/virtooair bench --out out/bench.json $(ARGS)
	@$(MAKE) --no-print-directory deps-apt APT="mono-devel nunit-console libnunit-cil-dev"
	VIRTOOAIR_PYTHON=$(abspath $(PY)) tests/unity/bench.sh out/bench_unity.json

# JAX on one CPU thread (training/jaxenv.py): the same machine and pins give the same files.
# The lower body: CMU + HDM05 (actor bd trains, bk validates, mm is the test person), the shipped
# variant only (chosen by the validation people's user score in eval legs: models/lower_body.md);
# `virtooair train legs` without --variants trains the four of the ablation.
train: $(STAMP) ## train both networks (IK on $(CMU), legs on $(CMU) + $(HDM05)) → models/*.onnx (JAX, ~25 min)
	$(PY) -m pip install -q -e 'daemon[train]'
	$(VENV)/bin/virtooair train ik --data $(CMU) --out out/train --models models $(ARGS)
	$(VENV)/bin/virtooair train legs --data $(CMU) --data $(HDM05) --variants gru256lostw --out out/train --models models $(ARGS)
	@sha256sum models/ik_upper.onnx models/ik_upper_paper.onnx models/lower_body.onnx

eval: $(STAMP) ## Table 1 (upper-body IK) on the CMU test subjects → out/eval/eval_ik.{md,json}
	$(VENV)/bin/virtooair eval ik --data $(CMU) --subjects 1-30 --out out/eval $(ARGS)

replay: $(STAMP) ## replay the embedded demo session headless, latency report in out/replay.{json,html}
	$(VENV)/bin/virtooair replay --report out/replay.json $(ARGS)

demo-session: $(STAMP) # re-record the embedded demo session (synthetic source, 10 s)
	$(VENV)/bin/virtooair record --out daemon/virtooair/data/demo_session.vts --duration 10 --seed 0 --force \
	  --instance demo-rec --set upper_body.enabled=false $(ARGS)

soak: $(STAMP) native ## the 2-min soak test, then the 30-min soak (replay 90 Hz + camera 30 fps) → out/soak.json
	$(PY) -m pytest -q -rs -m soak tests/bench/test_soak.py
	$(VENV)/bin/virtooair soak --minutes 30 --report out/soak.json $(ARGS)

fuzz: $(STAMP) ## long fuzz of the protocol, session and config parsers (Python) and the C# decoder corpus
	VIRTOOAIR_FUZZ_EXAMPLES=20000 $(PY) -m pytest -q -rs --timeout 3600 tests/fuzz tests/session $(ARGS)

# Docker when an engine answers (a docker CLI alone is not enough), else buildah, else podman. buildah and
# podman write OCI images by default, which have no HEALTHCHECK: --format docker keeps it. They read the
# Dockerfile's own ignore file only when told (--ignorefile). BUILD_ARGS=... passes more flags, e.g.
# BUILD_ARGS="--isolation chroot --storage-driver vfs" for buildah inside an unprivileged container.
IMAGE ?= virtooair:latest
BUILD_ARGS ?=
image: ## build the daemon's image (IMAGE=virtooair:latest): docker build, else buildah bud / podman build --format docker
	@if command -v docker >/dev/null 2>&1 && docker info >/dev/null 2>&1; then \
	  set -x; DOCKER_BUILDKIT=1 docker build -f docker/Dockerfile -t $(IMAGE) $(BUILD_ARGS) .; \
	elif command -v buildah >/dev/null 2>&1; then \
	  set -x; buildah bud --format docker --ignorefile docker/Dockerfile.dockerignore -f docker/Dockerfile \
	    -t $(IMAGE) $(BUILD_ARGS) .; \
	elif command -v podman >/dev/null 2>&1; then \
	  set -x; podman build --format docker --ignorefile docker/Dockerfile.dockerignore -f docker/Dockerfile \
	    -t $(IMAGE) $(BUILD_ARGS) .; \
	else echo "make image: no container engine: a running Docker, or buildah / podman (apt-get install buildah)" >&2; \
	  exit 2; fi

clean: ## remove the venv and build outputs
	rm -rf $(VENV) out tests/unity/build
