# nutation-sim: the README's two commands are `make demo` and `make test`.
# ROS picks the ROS 2 wheels' distro (kilted or jazzy); a sourced system ROS 2
# (ROS_DISTRO set) is used instead when present.
ROS ?= kilted
SHELL := /bin/bash
ifeq ($(ROS),kilted)
SFX :=
else
SFX := -$(ROS)
endif
VENV := .venv$(SFX)
ENV := source scripts/env.sh $(ROS) >/dev/null &&
# mypy checks the nodes against the default distro's rclpy, whose annotations it
# relies on; other distros' rclpy (Jazzy's is largely unannotated) would only
# produce noise there, so with them it checks the ROS-free code alone.
ifeq ($(ROS),kilted)
MYPY_ARGS :=
else
MYPY_ARGS := --exclude 'nutation_sim/(nodes/|orchestration/demo\.py)'
endif
PYTEST_ARGS ?=
# pytest-xdist: the ROS tests on one worker, one at a time (tests/conftest.py groups
# them), the ROS-free tests on the other; PYTEST_JOBS=0 runs everything in-process.
PYTEST_JOBS ?= 2
PYTEST_XDIST := $(if $(filter 0,$(PYTEST_JOBS)),,-n $(PYTEST_JOBS) --dist loadgroup)
OUT ?= out

.PHONY: setup setup-basilisk ros2-tools demo test lint typecheck pytest bench paper docker-test test-all-distros clean

# BASILISK=1 also installs the optional Basilisk extra (requirements/basilisk.txt).
setup:
	@bash scripts/setup.sh $(ROS) $(if $(filter 1,$(BASILISK)),--basilisk)

setup-basilisk:
	@bash scripts/setup.sh $(ROS) --basilisk

# Upstream ros2cli and launch (`ros2 launch`, `ros2 run`, `ros2 topic`...), not on PyPI:
# installed offline from the bundle beside the checkout into an ignored folder, for the
# tests that drive the suite through them (tests/nodes/test_launch.py). Without the
# bundle, those tests skip.
ROS2_TOOLS := tools/ros2-tools$(SFX)
ROS2_TOOLS_BUNDLE := ../shared/vendor/ros2-tools
ros2-tools: setup
	@if [ -f $(ROS2_TOOLS)/env.sh ]; then \
	  echo "ros2-tools: installed in $(ROS2_TOOLS)"; \
	elif [ -f $(ROS2_TOOLS_BUNDLE)/install.sh ]; then \
	  $(ENV) bash $(ROS2_TOOLS_BUNDLE)/install.sh $(CURDIR)/$(VENV)/bin/python $(CURDIR)/$(ROS2_TOOLS); \
	else \
	  echo "ros2-tools: no bundle at $(ROS2_TOOLS_BUNDLE); the tests that need ros2 launch skip"; \
	fi

demo: setup
	@$(ENV) python -m nutation_sim demo --out $(OUT)/demo

lint: setup
	@$(ENV) ruff check ros_ws/src tests benchmarks scripts studies && ruff format --check ros_ws/src tests benchmarks scripts studies

typecheck: setup
	@$(ENV) mypy $(MYPY_ARGS) ros_ws/src/nutation_sim/nutation_sim

pytest: setup ros2-tools
	@$(ENV) python -m pytest $(PYTEST_XDIST) $(PYTEST_ARGS)

test: setup ros2-tools
	@$(ENV) ruff check ros_ws/src tests benchmarks scripts studies
	@$(ENV) ruff format --check ros_ws/src tests benchmarks scripts studies
	@$(ENV) mypy $(MYPY_ARGS) ros_ws/src/nutation_sim/nutation_sim
	@$(ENV) python -m pytest $(PYTEST_XDIST) $(PYTEST_ARGS)

test-all-distros:
	$(MAKE) test ROS=kilted
	$(MAKE) test ROS=jazzy

bench: setup
	@$(ENV) python benchmarks/run_all.py --out $(OUT)/benchmarks $(BENCH_ARGS)

paper: setup
	@$(ENV) python -m nutation_sim reproduce --out $(OUT)/paper

docker-test:
	@bash docker/docker-test.sh

clean:
	rm -rf ros_ws/build* ros_ws/install* ros_ws/log* ros_ws/colcon-build*.log $(OUT)
