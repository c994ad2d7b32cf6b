# loco_vib — make demo | make test | make bench
PY      ?= python3
VENV    ?= .venv
VPY     := $(VENV)/bin/python
STAMP   := $(VENV)/.installed
export AMENT_PREFIX_PATH := $(abspath $(VENV))
export NUMBA_CACHE_DIR ?= $(abspath .numba_cache)
export MPLBACKEND := Agg

.PHONY: venv test bench demo colcon-check sample-bag calibrate table1-gap clean

# The Foxglove reading path for the bag compatibility test (test/test_foxglove_compat.py): npm packages
# pinned by test/foxglove/package-lock.json.
FOXGLOVE := test/foxglove/node_modules/.package-lock.json

venv: $(STAMP) $(FOXGLOVE)

$(FOXGLOVE): test/foxglove/package.json test/foxglove/package-lock.json
	cd test/foxglove && npm ci --no-audit --no-fund --loglevel=error
	touch $@

$(STAMP): setup.py package.xml
	$(PY) -m venv $(VENV)
	$(VPY) -m pip install --quiet --upgrade pip setuptools wheel
	$(VPY) -m pip install --quiet -e '.[ros,test]'
	touch $(STAMP)

test: venv
	OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 $(VPY) -m pytest -q test

# Build the package the way a ROS 2 workspace does (colcon, ament_python) and run an installed entry point.
COLCON_WS := build/colcon_ws
colcon-check: venv
	$(VPY) -m pip install --quiet colcon-common-extensions
	rm -rf $(COLCON_WS) && mkdir -p $(COLCON_WS)/src && ln -s $(abspath .) $(COLCON_WS)/src/loco_vib
	cd $(COLCON_WS) && PATH=$(abspath $(VENV))/bin:$$PATH colcon build --packages-select loco_vib \
	  --event-handlers console_direct- >colcon_build.log 2>&1 || (cat colcon_build.log; exit 1)
	cd $(COLCON_WS) && bash -c 'source install/setup.bash && ls install/loco_vib/lib/loco_vib && \
	  install/loco_vib/lib/loco_vib/loco-vib modal --speed 374 --count 3 && \
	  test -f install/loco_vib/share/loco_vib/config/crh_default.yaml && \
	  test -f install/loco_vib/share/loco_vib/config/scenarios/acceleration_run.yaml && \
	  test -f install/loco_vib/share/loco_vib/launch/loco_vib.launch.py && echo "colcon-check: ok"'

# The small committed sample bag (healthy 2 s, then an outer-race fault on the left axle box).
sample-bag: venv
	rm -rf bags/sample
	$(VENV)/bin/loco-vib simulate --duration 4 --fault outer_race@bearing_left:0.1@2 --seed 7 \
	  --start-time-ns 1700000000000000000 --quiet --out bags/sample

bench: venv
	OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 NUMBA_NUM_THREADS=1 $(VPY) -m bench

# Refit the assumed parameters to Table 1 (rad/s reading) and the bearing resonance; fails unless the
# default config holds the fitted values (loco_vib/analysis/calibration.py).
calibrate: venv
	OPENBLAS_NUM_THREADS=1 $(VPY) -m loco_vib.analysis.calibration --check

# Search the assumed values' ranges for a point with no rotor mode between Table 1's modes 3 and 4 (its gap,
# 90.24-141.97 Hz): the axle bending's extremes and the least intrusion into the gap (~15 min).
table1-gap: venv
	OPENBLAS_NUM_THREADS=1 $(VPY) -m loco_vib.analysis.table1_gap

demo: venv
	$(VENV)/bin/loco-vib demo

clean:
	rm -rf $(VENV) .numba_cache build *.egg-info test/foxglove/node_modules
