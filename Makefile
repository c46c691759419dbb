# The README's two set-up commands are `make run` and `make test`; both install into .venv/ first.
PY      := .venv/bin/python
STAMP   := .venv/.installed
EXTRAS  ?= test,mjx   # mjx: MuJoCo + MJX for the Panda domain, so that CI checks it too

.PHONY: install run test test-slow bench-env bench-student bench-lsts table1 table1-small table2 table2-small bench-turtlebot-env bench-turtlebot bench-panda-env bench-panda bench-planar-push bench-batch-rounding gpu-wheels clean

install: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || python3 -m venv .venv
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[$(EXTRAS)]'
	touch $(STAMP)

# The default job: LSTS on the paper's NineRooms gridworld, CPU-sized (2 trials), results under
# runs/nine_rooms-lsts/ (summary.json, metrics.jsonl, curves.npz, plots/).
RUN_ARGS ?= --domain gridworld --method lsts --trials 2 --seed 0 --out runs/nine_rooms-lsts

run: $(STAMP)
	$(PY) -m lsts_jax.run $(RUN_ARGS)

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

# The paper's Table 1: every method x 10 trials on NineRooms (GPU scale), or 3 trials with a
# 5e5 budget on a CPU; benchmarks/results/table1_<device>[_small].{json,md,png}
table1: $(STAMP)
	$(PY) benchmarks/table1.py

table1-small: $(STAMP)
	$(PY) benchmarks/table1.py --small

# The paper's Table 2 on search and rescue, with LSTS on the or-expanded spec beside it (GPU
# scale on the hall-key variant with whole episodes, benchmarks/table2.py says why; --small on
# the default map); benchmarks/results/table2_<device>[_small].{json,md,png}
table2: $(STAMP)
	$(PY) benchmarks/table2.py

table2-small: $(STAMP)
	$(PY) benchmarks/table2.py --small

bench-turtlebot-env: $(STAMP)
	$(PY) -m benchmarks.bench_turtlebot_env

# LSTS, LSTS^ct, DiRL^c, LFS on the TurtleBot arena (GPU scale; BENCH_ARGS=--small on a CPU);
# benchmarks/results/bench_turtlebot_<device>[_small].{json,md,png}
bench-turtlebot: $(STAMP)
	$(PY) benchmarks/bench_turtlebot.py $(BENCH_ARGS)

# MJX Panda push vs brax's pusher (brax 0.14.2 where installed; its absence is recorded)
bench-panda-env: $(STAMP)
	$(PY) -m benchmarks.bench_panda_env

# LSTS, DiRL^c, LFS with the HER Student on Panda push, 5 trials, in reached mode (`--preset
# panda`'s: the chain learnt no trial by 4e6) (GPU; BENCH_ARGS=--small: smoke). The rows that
# benchmarks/bench_panda_spots.sh runs call by call gather with BENCH_ARGS="--reuse --out
# runs/bench_panda_reached_rows"
bench-panda: $(STAMP)
	$(PY) benchmarks/bench_panda.py --reset-mode reached $(BENCH_ARGS)

# The same three methods on the planar surrogate of Panda push, 5 trials (CPU, about an hour;
# BENCH_ARGS=--small: smoke); benchmarks/results/bench_planar_push_<device>[_small].{json,md,png}
bench-planar-push: $(STAMP)
	$(PY) benchmarks/bench_planar_push.py --jobs 3 $(BENCH_ARGS)

# Which trial-batch sizes round a trial's chunk alike (docs/ARCHITECTURE.md), for the grid PPO
# and the planar HER Students; benchmarks/results/batch_rounding_<device>_<tag>.json (~10 min CPU)
PLANAR_HELPER := --domain planar_push --num-envs 8 --method lsts --seed 0 \
	--spec 'achieve near1 ; achieve p1 ; achieve near2 ; achieve p2'
bench-batch-rounding: $(STAMP)
	$(PY) -m benchmarks.batch_rounding --tag grid_ppo -- --domain gridworld --map key_corridor \
		--num-envs 8 --rollout-len 64 --minibatches 2 --window 40 --seed 0 --method lsts
	$(PY) -m benchmarks.batch_rounding --tag planar_her_64x64 -- $(PLANAR_HELPER) --her-hidden 64,64
	$(PY) -m benchmarks.batch_rounding --tag planar_her_3x256 -- $(PLANAR_HELPER) \
		--her-hidden 256,256,256

# The wheels the GPU machine installs (benchmarks/gpu_run.sh): .whl/{gridbench,mjx,pkg}
gpu-wheels:
	bash benchmarks/gpu_wheels.sh

clean:
	rm -rf .venv build dist *.egg-info
