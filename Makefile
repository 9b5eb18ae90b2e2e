# Two set-up commands (README): `make demo` installs sold-envs and renders a scripted-policy video of
# every task into a new run folder; `make test` installs tox and runs the test matrix. Both work on a
# fresh machine with Python 3.11 and network access to PyPI.
PY      ?= python3
VENV    ?= .venv
TOOLS   ?= .venv-tools
RUN     ?= runs/demo-$(shell date +%Y%m%d-%H%M%S)
export MUJOCO_GL ?= egl

.PHONY: demo install install-agent install-results test test-slow lint bench bench-agent gallery aggregate clean

demo: install
	$(VENV)/bin/sold-envs demo --out $(RUN)

install: $(VENV)/.installed

$(VENV)/.installed: constraints.txt packages/sold-envs/pyproject.toml
	$(PY) -m venv $(VENV)
	$(VENV)/bin/pip install -q --upgrade pip
	$(VENV)/bin/pip install -q -c constraints.txt -e packages/sold-envs pytest
	touch $@

install-agent: $(VENV)/.installed-agent  # sold-agent (and torch's CPU build) into the same venv

$(VENV)/.installed-agent: $(VENV)/.installed packages/sold-agent/pyproject.toml
	$(VENV)/bin/pip install -q -c constraints.txt -e packages/sold-envs -e packages/sold-agent
	touch $@

install-results: .venv-results/.installed  # the results scripts (rliable, matplotlib, submitit) in their own venv

.venv-results/.installed: constraints.txt results/requirements.txt packages/sold-envs/pyproject.toml
	$(PY) -m venv .venv-results
	.venv-results/bin/pip install -q --upgrade pip
	.venv-results/bin/pip install -q -c constraints.txt -e packages/sold-envs -r results/requirements.txt
	touch $@

# The runs behind the tables: one per method, task and seed (results/README.md says which committed runs are
# superseded: the Push run from before R11, the Reach-Specific-Relative run at 15,000 steps it continued, R18's run
# at 10,500 steps that sold_state_r18_resumed continued to 23,500)
TABLE_RUNS = results/bounds results/sold_cpu_recipe/sold results/sold_cpu_recipe/sold-state/SOLD-ReachSpecific-v0 \
	results/dreamerv3_cpu results/sold_state_reach_family/sold-state/SOLD-ReachDistinct-v0 \
	results/sold_state_reach_family/sold-state/SOLD-ReachDistinctGroups-v0 results/sold_state_relative_30k \
	results/sold_state_push results/sold_state_r12 results/sold_state_r13 results/sold_state_r14 \
	results/sold_state_r15 results/sold_state_r16 results/sold_state_r17 results/sold_state_r18_resumed \
	results/sold_state_r18_w10 results/sold_state_r18_reach results/sold_state_r18_clone results/sold_state_r19_reach \
	results/sold_state_r19_d640 results/sold_state_r20_reach results/sold_state_r19_groups results/sold_state_r21_reach \
	results/sold_state_r23_reach results/sold_state_r23_push results/sold_state_r23_groups_bc20k
# Runs the CPU table lists beside those, kept out of Table 1, which keeps one sold: the first differs from
# results/sold_cpu_recipe/sold only in its SAVi, so both are labelled by their savi_checkpoint (results.collect);
# the second is pixel sold with the privileged R23 cloning
CPU_TABLE_EXTRA = results/sold_pixel_savi4245 results/sold_pixel_r23_reach

aggregate: install-results  # Table 1 and the curves from the committed runs, into results/tables/
	.venv-results/bin/python -m results.aggregate $(TABLE_RUNS) --mixed-budgets --out results/tables  # CPU runs: equal wall time, not steps
	.venv-results/bin/python -m results.cpu_table $(TABLE_RUNS) $(CPU_TABLE_EXTRA) --out results/tables/cpu_five_tasks  # issue 19: the five CPU tasks

$(TOOLS)/.installed:
	$(PY) -m venv $(TOOLS)
	$(TOOLS)/bin/pip install -q 'tox>=4.20,<5' 'ruff==0.17.7'
	touch $@

test: $(TOOLS)/.installed
	$(TOOLS)/bin/tox run

test-slow: install-agent  # the checks marked slow (minutes), in the demo venv
	$(VENV)/bin/pytest -q -m slow tests

lint: $(TOOLS)/.installed
	$(TOOLS)/bin/ruff check .
	$(TOOLS)/bin/ruff format --check .

bench: install
	$(VENV)/bin/python benchmarks/env_throughput.py

bench-agent: install-agent
	$(VENV)/bin/python benchmarks/savi_step.py

gallery: install
	$(VENV)/bin/sold-envs gallery --out docs/gallery.png

clean:
	rm -rf $(VENV) $(TOOLS) .venv-results .tox
