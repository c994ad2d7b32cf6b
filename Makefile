# loco_vib — make demo | make test | make bench
PY      ?= python3
VENV    ?= .venv
VPY     := $(VENV)/bin/python
STAMP   := $(VENV)/.installed
export AMENT_PREFIX_PATH := $(abspath $(VENV))
export NUMBA_CACHE_DIR ?= $(abspath .numba_cache)
export MPLBACKEND := Agg

.PHONY: venv test bench demo clean

venv: $(STAMP)

$(STAMP): setup.py package.xml
	$(PY) -m venv $(VENV)
	$(VPY) -m pip install --quiet --upgrade pip setuptools wheel
	$(VPY) -m pip install --quiet -e '.[ros,test]'
	touch $(STAMP)

test: venv
	$(VPY) -m pytest -q test

bench: venv
	OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 NUMBA_NUM_THREADS=1 $(VPY) -m bench

demo: venv
	$(VENV)/bin/loco-vib demo

clean:
	rm -rf $(VENV) .numba_cache build *.egg-info
