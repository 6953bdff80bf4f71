# Two commands do everything on a fresh Debian machine:
#   make demo   set up (system packages, .venv, editable install) and generate the demo sequence
#   make test   set up and run the whole test suite
# make bench writes BENCHMARKS.md.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := .make
DEMO := output/cup_grasp
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= $(MUJOCO_GL)

.PHONY: setup demo test bench clean

$(STAMP)/system: scripts/install-system-packages.sh
	@mkdir -p $(STAMP)
	scripts/install-system-packages.sh
	@touch $@

$(STAMP)/venv: pyproject.toml $(STAMP)/system
	@mkdir -p $(STAMP)
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[dev]'
	# OpenCV 5 keeps its shape module (ShapeContextDistanceExtractor, a baseline of trackers/shapes)
	# in the contrib build. Three wheels install the same cv2 package (trackeval pulls in
	# opencv-python), so the contrib wheel of the same version goes in last: its files win.
	$(BIN)/python -m pip install -q --force-reinstall --no-deps \
	  "opencv-contrib-python-headless==$$($(BIN)/python -c 'import importlib.metadata as m; print(m.version("opencv-python-headless"))')"
	$(BIN)/python -c "import cv2; cv2.createShapeContextDistanceExtractor()"
	$(BIN)/python -m pip check
	@touch $@

setup: $(STAMP)/venv

# the tests (and bench_inspect) drive a real headless browser over the HTML reports and the inspector
$(STAMP)/test-system: scripts/install-system-packages.sh
	@mkdir -p $(STAMP)
	scripts/install-system-packages.sh chromium chromium-driver
	@touch $@

demo: setup
	@if [ -d $(DEMO) ] && $(BIN)/grasp-testbed verify $(DEMO) >/dev/null 2>&1; then \
	  echo "$(DEMO) is already complete and intact"; \
	else \
	  $(BIN)/grasp-testbed generate scenarios/demo/cup_grasp.yaml -o $(DEMO); \
	fi
	$(BIN)/grasp-testbed verify $(DEMO)
	$(BIN)/grasp-testbed info $(DEMO)
	$(BIN)/grasp-testbed preview $(DEMO) -o $(DEMO)_preview.png

test: setup $(STAMP)/test-system
	GRASP_TESTBED_REQUIRE_BROWSER=1 $(BIN)/python -m pytest -q -n 2 --dist loadscope

bench: setup $(STAMP)/test-system
	$(BIN)/python bench/bench_generate.py --output BENCHMARKS.md
	$(BIN)/python bench/bench_study.py --append BENCHMARKS.md
	$(BIN)/python bench/bench_body.py --append BENCHMARKS.md
	$(BIN)/python bench/bench_projection.py --append BENCHMARKS.md
	$(BIN)/python bench/bench_tracking.py --append BENCHMARKS.md
	$(BIN)/python bench/bench_blobs.py --append BENCHMARKS.md
	$(BIN)/python bench/bench_blob_camera.py --append BENCHMARKS.md
	$(BIN)/python bench/bench_executor.py --append BENCHMARKS.md
	$(BIN)/python bench/bench_studies.py --append BENCHMARKS.md
	$(BIN)/python bench/bench_external_detector.py --append BENCHMARKS.md
	$(BIN)/python bench/bench_faces.py --append BENCHMARKS.md
	$(BIN)/python bench/bench_hand_trackers.py --append BENCHMARKS.md
	$(BIN)/python bench/bench_ukf_sensitivity.py --append BENCHMARKS.md
	$(BIN)/python bench/bench_autoinit.py --append BENCHMARKS.md
	$(BIN)/python bench/bench_synergies.py --append BENCHMARKS.md
	$(BIN)/python bench/bench_shape.py --append BENCHMARKS.md
	$(BIN)/python bench/bench_lighting.py --append BENCHMARKS.md
	$(BIN)/python bench/bench_body_tracker.py --append BENCHMARKS.md
	$(BIN)/python bench/bench_crbm.py --append BENCHMARKS.md
	$(BIN)/python bench/bench_shapes.py --append BENCHMARKS.md
	$(BIN)/python bench/bench_inspect.py --append BENCHMARKS.md

clean:
	rm -rf $(STAMP) output
