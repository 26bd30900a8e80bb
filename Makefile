# Every target first runs the idempotent set-up (.venv, ROS 2 Jazzy, colcon build):
# on a fresh machine `make demo` or `make test` is the only command needed.
SHELL := /bin/bash
# exec: the command replaces the shell, so a signal to make (which passes SIGTERM on to its
# child) reaches the runner itself, which stops the run and keeps it.
# setup_env.bash puts the workspace's executables on PATH.
ENV := source ./setup_env.bash &&
ARGS ?=

.PHONY: setup demo run experiment mrclam test test-fast bench clean

setup:
	@bash tools/setup.sh

# The report's two-robot experiment, recorded into bags/demo, evaluated.
demo: setup
	@$(ENV) exec run_scenario --scenario paper_two_robots --out bags/demo --overwrite $(ARGS)

# Any run: make run ARGS="--scenario four_robots --fusion mean --out bags/four"
run: setup
	@$(ENV) exec run_scenario $(ARGS)

# The sweep of particle counts, fusion strategies and seeds: make experiment ARGS="--seeds 1,2"
experiment: setup
	@$(ENV) exec run_experiment --out bags/experiment $(ARGS)

# Import an MRCLAM dataset folder: make mrclam DATA=path/MRCLAM_Dataset7 [OUT=bags/mrclam7]
# [OVERWRITE=1] (OUT defaults to bags/<dataset folder>; DATA=<folder of datasets> names those
# inside; an existing OUT is refused unless OVERWRITE=1)
mrclam: setup
	@test -n "$(DATA)" || { echo 'usage: make mrclam DATA=<dataset folder> [OUT=<bag folder>] [OVERWRITE=1]'; exit 2; }
	@$(ENV) exec import_mrclam "$(DATA)" "$(or $(OUT),bags/$(notdir $(patsubst %/,%,$(DATA))))" $(if $(filter 1 yes true,$(OVERWRITE)),--overwrite) $(ARGS)

# Every test, in TEST_WORKERS pytest-xdist workers (each module on one worker, each worker
# its own part of the ROS domains): make test ARGS="tests/test_run_control.py -x";
# TEST_WORKERS=0 runs them in this one process (docs/testing.md).
TEST_WORKERS ?= 2
PYTEST := python -m pytest -n $(TEST_WORKERS) --dist loadgroup

test: setup
	@$(ENV) $(PYTEST) $(ARGS)

# The fast tier, for the edit-test loop: no DDS, no node process, nothing long.
test-fast: setup
	@$(ENV) $(PYTEST) --fast $(ARGS)

# The core's speed against particle count and map size, then one robot's time, memory and
# honesty on maps of 24, 1,000 and 10,000 landmarks (docs/big_maps.md).
bench: setup
	@$(ENV) python tools/bench_fastslam_core.py $(ARGS)
	@$(ENV) python tools/bench_big_map.py $(ARGS)

clean:
	rm -rf ros2_ws/build ros2_ws/install ros2_ws/log
