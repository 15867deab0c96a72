# Tabletop Perception Workbook
#   make demo   set up (venv, pinned packages, system library) and run the main job:
#               the PR2 perceives, recognises and sorts worlds 1-3 (writes out/)
#   make test   set up and run the unit tests on TEST_JOBS processes (pytest-xdist; default 2,
#               the reference machine's cores), then every notebook (quick mode) in JupyterLab
#               in headless Chromium (make test-unit, then make test-browser)
#   make test-full  every notebook in full mode (WORKBOOK_QUICK unset), as a learner's
#               Run All, and the retraining test (.ci/run runs both; the other full-mode
#               tests, minutes each, are run by hand)
#   make lab    open JupyterLab on the notebooks
#   make docs   the site in out/site/ (Sphinx + MyST-NB): docs/ pages, the notebooks rendered
#               from make test-full's full-mode runs in out/executed/ (executed here, in full
#               mode, where missing), the API reference; warnings are errors, and every
#               relative link of README.md, docs/ and the site must resolve (tests/test_docs.py)
#   make bench  run the benchmarks in bench/
#   make evaluate  run the evaluations the README quotes (full mode; 44 min on the 2-core machine
#               while others used it, 2026-12-24) and write their figures, the commit, the machine
#               and the date to out/evaluation/report.json (.ci/evaluate.py); the committed one is
#               docs/evaluation/report.json (docs/evaluation.md says how to renew it)
#   make strip  strip notebook outputs before committing (keeps nbval's checked cells)
#   make test-wheel  build the wheel, install it in a fresh venv, run it from an empty folder

PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test test-full docs lab lab-settings bench evaluate strip setup system-deps clean

demo: setup
	$(PY) -m workbook run --world all

TEST_JOBS ?= 2

# make test runs in two parts. test-unit: every test module on TEST_JOBS processes (--dist loadscope
# keeps each module on one process, in order). test-browser, after it, in one process: the hostile
# submissions (a fork bomb, endless loops up to their CPU limit), then every notebook in quick mode
# in JupyterLab in headless Chromium (tests/test_lab.py; each Run All bounded at 600 s). The
# notebooks' claims are checked in full mode, in make test-full's run (tests/test_notebook_execution.py,
# which checks them in quick mode when run by hand with WORKBOOK_QUICK=1);
# `pytest --nbval-lax notebooks` runs the notebooks under nbval.
.PHONY: test-unit test-browser
test: setup
	$(MAKE) --no-print-directory test-unit
	$(MAKE) --no-print-directory test-browser

test-unit: setup
	WORKBOOK_QUICK=1 $(PY) -m pytest -n $(TEST_JOBS) --dist loadscope --durations=15 tests \
	  --ignore=tests/test_notebook_execution.py --ignore=tests/test_grading_hostile.py --ignore=tests/test_lab.py

test-browser: setup
	WORKBOOK_QUICK=1 $(PY) -m pytest --durations=5 tests/test_grading_hostile.py tests/test_lab.py

# nbclient runs each notebook as nbconvert does (errors and checked outputs as nbval-lax does),
# in full mode, one notebook per process; the retraining test is skipped in quick mode.
test-full: setup
	env -u WORKBOOK_QUICK $(PY) -m pytest -n $(TEST_JOBS) --dist load --durations=15 tests/test_notebook_execution.py \
	  tests/test_capture_and_classifier.py::test_retraining_the_default_model_reproduces_its_card_and_file

# sphinx-build runs from the repository's root (-c docs: the configuration) so that the pages and
# the notebooks keep their relative links; -E reads every source again, since a notebook's
# executed copy in out/executed/ is newer than the file Sphinx knows.
docs: setup
	rm -rf out/site
	env -u WORKBOOK_QUICK $(VENV)/bin/sphinx-build -E -q -W --keep-going -c docs . out/site
	WORKBOOK_DOCS_SITE=out/site $(PY) -m pytest -q tests/test_docs.py

# JupyterLab refuses to run as root unless told; a learner's container often is root.
lab: setup
	$(VENV)/bin/jupyter lab notebooks $$( [ "$$(id -u)" = 0 ] && echo --allow-root )

bench: setup
	$(PY) bench/camera.py
	$(PY) bench/perception.py
	$(PY) bench/features.py
	$(PY) bench/recognition.py
	$(PY) bench/viewer.py
	$(PY) bench/startup.py
	$(PY) bench/capture.py
	$(PY) bench/train.py
	$(PY) bench/run.py
	$(PY) bench/scaleout.py

evaluate: setup
	$(PY) .ci/evaluate.py --out out/evaluation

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
	$(MAKE) --no-print-directory lab-settings
	touch $(STAMP)

# JupyterLab as a learner should meet it. Dash (which Open3D pulls in) drops a source extension
# that asks for a "Build" in a dialog every time a notebook opens; the workbook does not use
# it, so it is uninstalled with JupyterLab's own command. The news pop-up is switched off.
lab-settings:
	$(VENV)/bin/jupyter labextension uninstall --no-build @plotly/dash-jupyterlab >/dev/null 2>&1 || true
	mkdir -p $(VENV)/share/jupyter/lab/settings
	printf '%s\n' '{"@jupyterlab/apputils-extension:notification": {"fetchNews": "false", "checkForUpdates": false}}' \
	  > $(VENV)/share/jupyter/lab/settings/overrides.json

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
