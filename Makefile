# parabot — two commands: `make demo` (the main job) and `make test` (all tests).
# Both set up the embedded ROS 2 Jazzy environment first (idempotent; seconds when nothing changed).
SHELL := /bin/bash
ENV := scripts/with_env.sh
NODE ?=
BAG ?=
ARGS ?=

.PHONY: all setup build demo test run bringup replay bench urdf clean identify

all: demo

setup:
	@scripts/setup_env.sh

build: setup

demo: setup
	@$(ENV) python -m parabot_control.demo $(ARGS)

test: setup
	@$(ENV) python -m pytest $(ARGS)

run: setup
	@[ -n "$(NODE)" ] || { echo "usage: make run NODE=<node> [ARGS='...']"; exit 2; }
	@scripts/run_node.sh $(NODE) $(ARGS)

bringup: setup
	@$(ENV) ros_ws/install/parabot_control/lib/parabot_control/bringup $(ARGS)

replay: setup
	@[ -n "$(BAG)" ] || { echo "usage: make replay BAG=bags/<dir or .mcap> [ARGS='...']"; exit 2; }
	@case " $(ARGS) " in \
	  *" --viz "*) $(ENV) ros_ws/install/parabot_control/lib/parabot_control/bringup --replay $(abspath $(BAG)) $(ARGS) ;; \
	  *) scripts/run_node.sh player_node --ros-args -p bag:=$(abspath $(BAG)) $(ARGS) ;; \
	esac

bench: setup
	@for b in benchmarks/bench_*.py; do echo "== $$b"; $(ENV) python $$b || exit 1; done

# identify the arm's dynamics from its own bags (end to end with --plant; parabot_control/identify.py)
identify: setup
	@$(ENV) python -m parabot_control.identify $(ARGS)

urdf: setup
	@$(ENV) python -m parabot_model.urdf config/parabot.yaml -o ros_ws/src/parabot_model/urdf/parabot.urdf

clean:
	rm -rf ros_ws/build ros_ws/install ros_ws/log
