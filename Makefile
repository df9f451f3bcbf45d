# Two commands on a fresh machine:  make demo  |  make test
# Each creates .venv on first use: torch==2.13.0 (CPU wheel) first, then the project and its
# dev extra. As root, it installs Debian's libusb-1.0-0 (open3d needs it) and proj-data (the
# EGM96 geoid grid for GeoJSON's ellipsoidal heights) when they are missing.

VENV ?= .venv
PYTHON ?= python3
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp

.PHONY: setup demo test lint bench table maps clean

$(STAMP): pyproject.toml
	@if [ "$$(id -u)" = 0 ] && [ -z "$$($(PYTHON) -c 'import ctypes.util as u; print(u.find_library("usb-1.0") or "")')" ]; then \
		echo "installing libusb-1.0-0 (needed by open3d)"; \
		apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libusb-1.0-0; \
	fi
	@if [ "$$(id -u)" = 0 ] && ! command -v ip >/dev/null; then \
		echo "installing iproute2 (the ArduCopter conformance tests bring up loopback in a private namespace)"; \
		apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq iproute2; \
	fi
	@if [ "$$(id -u)" = 0 ] && [ ! -f /usr/share/proj/egm96_15.gtx ]; then \
		echo "installing proj-data (EGM96 geoid grid)"; \
		apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq proj-data; \
	fi
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q torch==2.13.0
	$(BIN)/python -m pip install -q -e '.[dev]'
	touch $(STAMP)

setup: $(STAMP)

demo: setup
	mkdir -p out
	$(BIN)/cargo-prm indoor plan --out out/path.csv --plot out/plan.png
	$(BIN)/cargo-prm urban plan --hold 10 --out out/urban_mission.plan --plot out/urban.png
	$(BIN)/cargo-prm demo --out out

test: setup
	$(BIN)/ruff check .
	$(BIN)/python -m pytest

lint: setup
	$(BIN)/ruff check .

# bench_compiled.py compiles tools/ompl_harness.cpp against Debian's OMPL and FCL (C++):
# installed here when missing (as root); never a runtime dependency.
BENCH_DEBS := libompl-dev libfcl-dev g++

bench: setup
	@if [ "$$(id -u)" = 0 ] && ! dpkg -s $(BENCH_DEBS) >/dev/null 2>&1; then \
		echo "installing $(BENCH_DEBS) (the compiled OMPL comparison)"; \
		apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $(BENCH_DEBS); \
	fi
	$(BIN)/python tools/bench_prm.py
	$(BIN)/python tools/bench_urban.py
	$(BIN)/python tools/bench_compiled.py

table: setup
	$(BIN)/python tools/table_connection_distance.py

maps: setup
	$(BIN)/python tools/make_indoor_maps.py
	$(BIN)/python tools/make_city.py
	$(BIN)/cargo-prm scene from-osm scenes/urban/osm/helsinki_centre.osm.pbf \
		--out scenes/urban/helsinki.glb --ground-alt 10 --name helsinki \
		--default-start=-367,-525,20 --default-goal 336,630,20

clean:
	rm -rf $(VENV) out .pytest_cache .ruff_cache
