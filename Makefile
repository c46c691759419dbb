# The README's two set-up commands are `make run` and `make test`; both install into .venv/ first.
PY      := .venv/bin/python
STAMP   := .venv/.installed
EXTRAS  ?= test

GRID_SPEC := ((achieve hard_key or achieve easy_key) ; achieve door_open ; achieve goal) ensuring !lava
GRID_PREDICATES := hard_key,easy_key,door_open,goal,lava

.PHONY: install run test test-slow bench-env bench-student bench-lsts clean

install: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || python3 -m venv .venv
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[$(EXTRAS)]'
	touch $(STAMP)

# Until the LSTS trainer lands, the default job is the furthest working part: compile the
# NineRooms objective and write its graph and reward machine under runs/.
run: $(STAMP)
	mkdir -p runs/nine_rooms_spec
	$(PY) -m lsts_jax.spec "$(GRID_SPEC)" --predicates $(GRID_PREDICATES) --json > runs/nine_rooms_spec/spec.json.tmp
	mv runs/nine_rooms_spec/spec.json.tmp runs/nine_rooms_spec/spec.json
	$(PY) -m lsts_jax.spec "$(GRID_SPEC)" --png runs/nine_rooms_spec/dag.png
	$(PY) -m lsts_jax.spec "$(GRID_SPEC)" --predicates $(GRID_PREDICATES)

test: $(STAMP)
	$(PY) -m pytest -q

test-slow: $(STAMP)
	$(PY) -m pytest -q -m slow

bench-env: $(STAMP)
	$(PY) benchmarks/bench_env.py

bench-student: $(STAMP)
	$(PY) benchmarks/bench_student.py

bench-lsts: $(STAMP)
	$(PY) benchmarks/bench_lsts.py

clean:
	rm -rf .venv build dist *.egg-info
