# FOCUS foot pipeline. `make demo` and `make test` are all a newcomer needs.
SHELL := /bin/bash
PY ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
export OMP_WAIT_POLICY ?= PASSIVE
export PYTHONDONTWRITEBYTECODE = 1

# Debian libraries that `import bpy` needs on a minimal system.
DEB_LIBS := libx11-6 libxrender1 libxfixes3 libxi6 libxkbcommon0 libsm6 libgl1 libegl1

.PHONY: setup test test-slow test-all demo demo-train dataset train scene predict reconstruct eval bench clean-demo browser slurm textures

setup: $(STAMP)

$(STAMP): requirements.txt constraints.txt pyproject.toml
	@missing=""; for p in $(DEB_LIBS); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then echo "installing Debian libraries:$$missing"; \
	  (apt-get update -qq && apt-get install -y -qq $$missing) || echo "warning: could not install$$missing (bpy may fail to import)"; fi
	@test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q -c constraints.txt torch==2.13.0
	$(BIN)/pip install -q -c constraints.txt -r requirements.txt
	$(BIN)/pip install -q -c constraints.txt --no-deps --no-build-isolation -e .
	@touch $(STAMP)

browser:
	@command -v chromium >/dev/null || (apt-get update -qq && apt-get install -y -qq chromium) \
	  || echo "warning: chromium not installed; the report screenshot test will be skipped"

test: setup
	$(BIN)/python -m pytest -q -m "not slow and not gpu" --timeout=900

# Debian's one-node SLURM for the scale-out test of the slow tier (skipped when missing).
slurm:
	@command -v slurmctld >/dev/null || (apt-get update -qq && apt-get install -y -qq slurm-wlm munge) \
	  || echo "warning: slurm-wlm not installed; the SLURM test will be skipped"

test-slow: setup slurm
	$(BIN)/python -m pytest -q -m "slow" --timeout=3600

test-all: setup
	$(BIN)/python -m pytest -q --timeout=3600

dataset: setup
	$(BIN)/python -m synth.dataset

# Floor photos (wood, parquet, tiles, carpets, rugs, concrete, stone) from the free texture
# sets of these Debian packages into cache/textures/{train,heldout} and SOURCES.json (licences:
# docs/textures.md); fetched at build time, never committed. Use: texture_dir=cache/textures/train
TEXTURE_DEBS := sweethome3d sweethome3d-furniture ufoai-textures

textures: setup
	@tmp=$$(mktemp -d); trap 'rm -rf "$$tmp"' EXIT; chmod a+rwx "$$tmp"; \
	(cd "$$tmp" && (apt-get download -qq $(TEXTURE_DEBS) 2>/dev/null \
	  || (apt-get update -qq && apt-get download -qq $(TEXTURE_DEBS)))) \
	  || { echo "error: apt-get download $(TEXTURE_DEBS) failed"; exit 1; }; \
	$(BIN)/python -m synth.textures debs="$$tmp" out=cache/textures

scene: setup
	$(BIN)/python -m synth.scene

train: setup
	$(BIN)/python -m train

predict: setup
	$(BIN)/python -m train.predict scene=data/scene

reconstruct: setup
	$(BIN)/python -m reconstruct

eval: setup
	$(BIN)/python -m reconstruct.eval

demo: setup browser
	$(BIN)/python -m pipeline.demo

demo-train: setup browser
	$(BIN)/python -m pipeline.demo from_scratch=true out=demo-train

bench: setup
	@for b in benchmarks/[a-z]*.py; do m=$$(basename $$b .py); echo "== benchmarks.$$m"; $(BIN)/python -m benchmarks.$$m || exit 1; done

clean-demo:
	rm -rf demo
