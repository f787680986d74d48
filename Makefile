# Phong Study: every target first builds the venv(s) it needs, so a fresh clone needs only these.
#   make demo    render the demo sphere in Blender 4.5 and verify it against the formula
#   make test    full suite in both venvs: Python 3.11 + bpy 4.5 LTS, Python 3.13 + bpy 5.x,
#                then the real-Blender tier (tests/real_blender) in a real Blender program:
#                Debian's, in a chroot built once under $(REAL_BLENDER_ROOT) (needs root), or
#                the one $PHONG_REAL_BLENDER names
#   make quick   fast loop: tests not marked slow, in .venv311 only
#   make lint    ruff on the repo (complexity included), mypy on the core
# PYTEST_ARGS="-k lighting -x" passes extra pytest arguments to test / quick.

SHELL := /bin/bash
.SHELLFLAGS := -euo pipefail -c
PYTEST_ARGS ?=
# Outside every clone, so a second run on this machine reuses it (about 3 minutes, 1.7 GB).
REAL_BLENDER_ROOT ?= $(HOME)/.cache/phong-study/blender-root

.PHONY: demo test quick lint venvs clean

# A venv is (re)installed when missing, half-built, or older than pyproject.toml.
.venv311/.phong-installed: pyproject.toml
	.ci/make-venv .venv311 3.11
.venv313/.phong-installed: pyproject.toml
	.ci/make-venv .venv313 3.13

venvs: .venv311/.phong-installed .venv313/.phong-installed

demo: .venv311/.phong-installed
	.venv311/bin/blender-phong render --demo sphere --mode phong -o out/demo
	.venv311/bin/blender-phong verify out/demo

# Both venvs and the real-Blender tier always run (a failure in one still shows the others),
# then .ci/summary.py adds them up and fails on any failure, on a run with no tests, or on a run
# where no Blender test of its kind ran (so a broken tier can never pass by skipping).
test: venvs
	rm -rf out/test && mkdir -p out/test
	@rc=0; \
	for v in 311 313; do \
	  echo "=============== pytest in .venv$$v ==============="; \
	  .venv$$v/bin/python -m pytest --blender=require --real-blender=off --durations=20 \
	    --summary-json=out/test/summary-$$v.json $(PYTEST_ARGS) || rc=1; \
	done; \
	echo "=============== real Blender (tests/real_blender) ==============="; \
	if [ -n "$${PHONG_REAL_BLENDER:-}" ] || .ci/real-blender "$(REAL_BLENDER_ROOT)"; then \
	  PHONG_BLENDER_ROOT="$(REAL_BLENDER_ROOT)" .venv311/bin/python -m pytest tests/real_blender \
	    --real-blender=require --durations=20 --summary-json=out/test/summary-real.json $(PYTEST_ARGS) || rc=1; \
	else \
	  echo "make test: FAILED to build the real Blender under $(REAL_BLENDER_ROOT)"; rc=1; \
	fi; \
	python3 .ci/summary.py --require-blender --real-blender=real-blender \
	  .venv311=out/test/summary-311.json .venv313=out/test/summary-313.json \
	  real-blender=out/test/summary-real.json \
	  | tee out/test/summary.txt || rc=1; \
	exit $$rc

quick: .venv311/.phong-installed
	.venv311/bin/python -m pytest -m "not slow" --real-blender=off $(PYTEST_ARGS)

lint: .venv311/.phong-installed
	.venv311/bin/ruff check --extend-exclude '.venv*' .
	.venv311/bin/mypy

# Leaves the venvs (about 1 GB each): `rm -rf .venv311 .venv313` to rebuild them.
clean:
	rm -rf out
