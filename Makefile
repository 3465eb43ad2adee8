# ris_thz — common tasks. `make train` and `make test` are all a new user needs.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
EXTRAS ?= dev,itu,launchers,tensorboard
# Everything the project writes lands below runs/ (wandb offline files and caches included).
export WANDB_DIR        ?= $(CURDIR)/runs/wandb
export WANDB_CACHE_DIR  ?= $(CURDIR)/runs/.cache/wandb
export WANDB_CONFIG_DIR ?= $(CURDIR)/runs/.cache/wandb-config
export MPLCONFIGDIR     ?= $(CURDIR)/runs/.cache/matplotlib
export WANDB_MODE       ?= offline

.PHONY: install install-raytrace test-raytrace test docs mutate train bench bench-gpu evaluate figures scenario-plot dashboard clean

$(VENV)/.installed: pyproject.toml constraints-cpu.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c constraints-cpu.txt -e ".[$(EXTRAS)]"
	touch $@

install: $(VENV)/.installed  ## create .venv with the CPU torch pin

# The ray tracer (scenario=raytraced): the raytrace extra (sionna-rt) and an LLVM >= 16 for Dr.Jit's CPU backend
# (Debian / Ubuntu: libllvm19; the system's LLVM 14 / 15 fail). ris_thz.channel.raytrace finds the library and sets
# DRJIT_LIBLLVM_PATH itself. Each step says why when it fails.
install-raytrace: $(VENV)/.installed  ## add the ray tracer: sionna-rt (extra raytrace) + libllvm19
	$(PY) -m pip install --quiet -c constraints-cpu.txt -e ".[raytrace]"
	@if ls /usr/lib/*/libLLVM.so.19* /usr/lib/llvm-19/lib/libLLVM*.so* >/dev/null 2>&1; then echo "libllvm19: present"; \
	elif ! command -v apt-get >/dev/null; then echo "install-raytrace: no apt-get here; install LLVM >= 16 (libLLVM.so) yourself or set DRJIT_LIBLLVM_PATH" >&2; exit 1; \
	else (apt-get install -y -q libllvm19 || (apt-get update -q && apt-get install -y -q libllvm19)) >/dev/null \
	  || { echo "install-raytrace: apt-get install libllvm19 failed (root and a Debian / Ubuntu package source with LLVM 19 needed)" >&2; exit 1; }; fi

test-raytrace: $(VENV)/.installed  ## the ray-tracing tests only (they skip without the raytrace extra)
	WANDB_MODE=disabled $(PY) -m pytest tests/channel/test_raytrace.py tests/experiments/test_raytraced.py

TEST_JOBS ?= auto  # pytest-xdist workers (auto = one per core); TEST_JOBS=0 runs every test in one process
test: $(VENV)/.installed  ## run the test suite (wandb disabled), one worker per core, a test file per worker
	WANDB_MODE=disabled $(PY) -m pytest -n $(TEST_JOBS) --dist loadfile tests

docs: $(VENV)/.installed  ## regenerate docs/configuration.md and the apps' --help from the config schemas
	$(PY) tools/gen_config_docs.py

mutate: $(VENV)/.installed  ## mutation check of the physics modules (curated one-line mutations, several minutes)
	OMP_NUM_THREADS=1 WANDB_MODE=disabled $(PY) tools/mutate.py $(ARGS)

train: $(VENV)/.installed  ## default training job (quick budget); override with ARGS="hop=2 users=32"
	$(PY) -m ris_thz.train $(ARGS)

evaluate: $(VENV)/.installed  ## classical schemes on held-out channels; ARGS="schemes=[zf_no_ris,ao]"
	$(PY) -m ris_thz.evaluate $(ARGS)

bench: $(VENV)/.installed  ## throughput and quality tables (CPU)
	$(PY) -m benchmarks $(ARGS)

bench-gpu: $(VENV)/.installed  ## short GPU timing script (needs a CUDA torch and a GPU)
	$(PY) -m benchmarks.gpu $(ARGS)

figures: $(VENV)/.installed  ## the paper's six figures and three beyond it at quick scale, PNG + CSV + REPORT.md
	$(PY) -m ris_thz.figures $(ARGS)

scenario-plot: $(VENV)/.installed  ## top view of a scenario as PNG
	$(PY) -m ris_thz.experiments.scenario_plot $(ARGS)

# make dashboard SWEEP=<sweep dir>: one sweep (SWEEP=last: the newest under runs/multirun); default: all of runs/
DASHBOARD_DIR = $(if $(SWEEP),$(if $(filter last,$(SWEEP)),$(lastword $(sort $(wildcard runs/multirun/*/*))),$(SWEEP)),runs)
dashboard: $(VENV)/.installed  ## TensorBoard on http://localhost:6006 over runs/, or one sweep's jobs side by side: SWEEP=<dir>|last
	@test -d "$(DASHBOARD_DIR)" || { echo "error: SWEEP: no such dir: '$(DASHBOARD_DIR)'" >&2; exit 2; }
	$(VENV)/bin/tensorboard --logdir "$(DASHBOARD_DIR)" --host 127.0.0.1 --port 6006

clean:
	rm -rf $(VENV) .pytest_cache
