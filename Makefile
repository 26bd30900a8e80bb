# Every target first runs the idempotent set-up (.venv, ROS 2 Jazzy, colcon build):
# on a fresh machine `make demo` or `make test` is the only command needed.
SHELL := /bin/bash
ENV := source ./setup_env.bash &&
ARGS ?=

.PHONY: setup demo test bench run clean

setup:
	@bash tools/setup.sh

demo: setup
	@$(ENV) python tools/smoke_check.py

test: setup
	@$(ENV) python -m pytest

bench: setup
	@$(ENV) python tools/bench_fastslam_core.py

clean:
	rm -rf ros2_ws/build ros2_ws/install ros2_ws/log
