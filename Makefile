# One command sets everything up and runs the main job; one sets up and runs the tests.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
# torch is pinned: an unpinned torch pulls a multi-GB CUDA build (docs/dependencies.md).
TORCH  := torch==2.13.0
DEMO_RUNS := passive/backprop,passive/backmodel,middle/backmodel,farlimit/backmodel,faradapt/backmodel,middle/backmodel-query,far/backmodel-query,farlimit/backmodel-query,faradapt/backmodel-query

.PHONY: setup demo test bench lint clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[dev,rl,ray,mujoco]' $(TORCH)
	@# compile the numba kernels once (cached on disk), so the first `make demo` does not wait ~30 s; the
	@# second run compiles the per-step kernel of every other body (agents/fast.py)
	$(VENV)/bin/turni compare --runs $(DEMO_RUNS) --seeds 1 --steps 50 --no-figures --no-progress \
	  --out $(VENV)/warmup > /dev/null
	$(VENV)/bin/turni run --env TurniIR-v0 --hidden 4 --model-inputs action+obs --steps 50 --no-progress > /dev/null
	rm -rf $(VENV)/warmup
	touch $(STAMP)

setup: $(STAMP)

## The main job: the thesis's strategy comparison on the default env (chapter 6, Fig. 6.3), the thesis's
## five pairs beside the same strategies with the remedy for the wrong-signed basin (+gate, issue 9).
demo: $(STAMP)
	$(VENV)/bin/turni compare --env TurniLinear-v0 --controller turni \
	  --runs $(DEMO_RUNS) \
	  --seeds 25 --steps 20000 --out runs/compare

## The whole test suite.
test: $(STAMP)
	MPLBACKEND=Agg RAY_AUTH_MODE=disabled $(PY) -m pytest -q

bench: $(STAMP)
	$(VENV)/bin/turni bench --json bench.json

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

clean:
	rm -rf $(VENV) runs bench.json
