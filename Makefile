# mpo-lightning: `make help` lists the targets.
PYTHON_SYS ?= python3
VENV       ?= .venv
PY         := $(VENV)/bin/python
TORCH_SPEC ?= torch==2.13.0
ARGS       ?=
OUTPUTS    ?= outputs
DATA       ?= synthetic
DATA_ROOT  ?=
QUICK      ?=
FOLDS      ?=
# pytest-xdist workers of `make test` (each torch takes one thread); 0: one process
TEST_WORKERS ?= 2
REPRO      = $(PY) -m mpo_lightning.reproduce outputs=$(OUTPUTS) data=$(DATA) \
             $(if $(DATA_ROOT),data_root=$(DATA_ROOT)) $(if $(QUICK),quick=true) \
             $(if $(FOLDS),folds=$(FOLDS))

.DEFAULT_GOAL := help
.PHONY: help install test test-fast train tensorboard lint clean docs docs-serve bench reproduce-table3 reproduce-unimodal reproduce-figures readme-figures keep-results rekey-runs real-pictures drive-timeline sim2real

help:  ## list the targets
	@grep -E '^[a-zA-Z0-9_-]+:.*## ' $(MAKEFILE_LIST) | awk -F':.*## ' '{printf "  make %-16s %s\n", $$1, $$2}'

install:  ## .venv + torch (CPU wheel) + this package with dev extras + Open3D's libusb
	@if ! ldconfig -p | grep -q 'libusb-1.0.so.0'; then \
	  echo "installing libusb-1.0-0 (needed by Open3D)"; \
	  SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
	  $$SUDO apt-get update -qq && $$SUDO apt-get install -y -qq libusb-1.0-0 >/dev/null; \
	fi
	$(PYTHON_SYS) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q "$(TORCH_SPEC)"
	$(PY) -m pip install -q -e ".[dev]"
	$(PY) -c "import torch, open3d, lightning, hydra, captum; print('ok: torch', torch.__version__, '| open3d', open3d.__version__, '| lightning', lightning.__version__)"

test:  ## the whole test suite (CI runs exactly this), on TEST_WORKERS=2 workers
	$(PY) -m pytest -q -x --durations=10 -n $(TEST_WORKERS) --dist loadgroup tests

test-fast:  ## the unit tier while working (tests/unit, no end-to-end run): under 2 min on 2 cores
	$(PY) -m pytest -q -x -n $(TEST_WORKERS) --dist loadgroup -m "not e2e" tests/unit

train:  ## one fold with the defaults (ARGS="model=vgg_hcc fold=3" to override)
	$(PY) -m mpo_lightning.train $(ARGS)

tensorboard:  ## TensorBoard over every run in outputs/
	$(VENV)/bin/tensorboard --logdir outputs

reproduce-table3:  ## the paper's multi-modal table, paper profile (QUICK=1: the CPU profile; FOLDS=0..2: some folds only; DATA=mpo_sparse DATA_ROOT=dir; OUTPUTS=dir)
	$(REPRO) table3

reproduce-unimodal:  ## the paper's uni-modal table: 4 VGG variants + ResNet-20, depth and reflectance
	$(REPRO) unimodal

reproduce-figures:  ## the paper's result figures (OUTPUTS/figures/), from the uni-modal table's runs (run what is missing)
	$(REPRO) figures

readme-figures:  ## docs/figures/quick/: the README's and docs' figures and their numbers, drawn from the ledger results/32-true (no checkpoint)
	$(PY) -m mpo_lightning.reproduce figures quick=true outputs=results/32-true
	cp results/32-true/figures/*.png results/32-true/figures/*.json docs/figures/quick/

RESULTS ?=
keep-results:  ## copy each run's metrics.json and the tables from OUTPUTS into the ledger RESULTS=results/<precision> (git keeps those)
	@test -n "$(RESULTS)" || { echo "error: keep-results needs RESULTS=results/<precision> (e.g. results/32-true)" >&2; exit 2; }
	$(PY) -m mpo_lightning.ledger $(OUTPUTS) $(RESULTS)

rekey-runs:  ## make the config keys of OUTPUTS' runs written before 2026-12-17 placeless, in place (a moved folder's finished runs count as done again)
	$(PY) -m mpo_lightning.ledger $(OUTPUTS) rekey=true

docs:  ## the documentation site (docs/, mkdocs.yml) into site/, every link checked
	$(PY) -m mkdocs build --strict

docs-serve:  ## the documentation site served at http://127.0.0.1:8000, rebuilt on every edit
	$(PY) -m mkdocs serve

SHARED ?= ../shared
EVAL   ?= $(SHARED)/real_places.csv
sim2real:  ## the recommended simulator-only model, trained from nothing into OUTPUTS=dir, scored on EVAL=<labels csv> (default ../shared/real_places.csv)
	$(PY) -m mpo_lightning.sim2real outputs=$(OUTPUTS) eval=$(EVAL)

real-pictures:  ## docs/real/*.png: inspect's pictures of the real scans in $(SHARED)/real, beside simulated ones
	@for pair in nuscenes_n015_lidar_top.pcd.bin:urban hdl32e_road.pcap:residential \
	  kitti_seq00_000000.bin:residential hdl32e_indoor.pcd:parking_in sparse_mpo_depth_sample.npy:urban; do \
	  f=$${pair%%:*}; c=$${pair##*:}; \
	  $(PY) -m mpo_lightning.inspect $(SHARED)/real/$$f out=docs/real/$${f%%.*}.png compare=$$c || exit 1; \
	done
	$(PY) -m mpo_lightning.inspect $(SHARED)/real/kitti_seq00_000000.bin sensor=hdl64e \
	  out=docs/real/kitti_seq00_000000_hdl64e.png compare=residential

CKPT ?= outputs/unimodal_quick/vgg/depth/fold=0/checkpoints/best.ckpt
drive-timeline:  ## docs/figures/drive_timeline.png: a simulated drive (outdoor parking, residential, urban) through predict smooth=hmm (CKPT=model)
	$(PY) -m mpo_lightning.drive out=data/drive places=parking_out,residential,urban scans=20 set=0
	$(PY) -m mpo_lightning.predict ckpt=$(CKPT) input=data/drive out=docs/figures/drive.csv smooth=hmm
	mv docs/figures/drive_drive_timeline.png docs/figures/drive_timeline.png

bench:  ## measured figures against their goals (BENCH_JSON=file to keep them)
	$(PY) -m mpo_lightning.bench $(if $(BENCH_JSON),json=$(BENCH_JSON))

lint:  ## ruff
	$(VENV)/bin/ruff check src tests

clean:  ## remove caches and build litter (keeps outputs/ and data/)
	rm -rf .pytest_cache .ruff_cache build src/*.egg-info
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
