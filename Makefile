# Tabletop Perception Workbook
#   make demo   set up (venv, pinned packages, system library) and run the main job:
#               the PR2 perceives, recognises and sorts worlds 1-3 (writes out/)
#   make test   set up and run the unit tests and every notebook (quick mode)
#   make lab    open JupyterLab on the notebooks
#   make bench  run the benchmarks in bench/
#   make strip  strip notebook outputs before committing (keeps nbval's checked cells)
#   make test-wheel  build the wheel, install it in a fresh venv, run it from an empty folder

PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test lab bench strip setup system-deps clean

demo: setup
	$(PY) -m workbook run --world all

test: setup
	WORKBOOK_QUICK=1 $(PY) -m pytest tests notebooks --nbval-lax

lab: setup
	$(VENV)/bin/jupyter lab notebooks

bench: setup
	$(PY) bench/camera.py
	$(PY) bench/perception.py
	$(PY) bench/features.py
	$(PY) bench/recognition.py
	$(PY) bench/capture.py
	$(PY) bench/train.py
	$(PY) bench/run.py
	$(PY) bench/scaleout.py

strip: setup
	$(PY) .ci/strip_notebooks.py --execute

.PHONY: test-wheel
test-wheel:
	PYTHON=$(PYTHON) bash .ci/wheel-check

setup: system-deps $(STAMP)

$(STAMP): environment.txt pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade "pip>=23" "setuptools>=77"
	$(PY) -m pip install --quiet -r environment.txt
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e . || $(PY) -m pip install --quiet --no-deps -e .
	touch $(STAMP)

# Open3D's Linux wheels need libusb-1.0 from the system (Debian/Ubuntu: libusb-1.0-0).
system-deps:
	@if [ "$$(uname -s)" = Linux ] && ! { /sbin/ldconfig -p 2>/dev/null || ldconfig -p 2>/dev/null; } | grep -q 'libusb-1.0.so.0'; then \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    echo "Installing libusb-1.0-0 (needed by Open3D) with apt-get"; \
	    DEBIAN_FRONTEND=noninteractive apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libusb-1.0-0; \
	  else \
	    echo "Open3D needs the system library libusb-1.0. Install it, then run make again:"; \
	    echo "    sudo apt-get install libusb-1.0-0"; \
	    exit 1; \
	  fi; \
	fi

clean:
	rm -rf $(VENV) out notebooks/out
