"""The recurrent (GRU) PPO Student: resets, backpropagation through time, a memory task, the CLI.

Feed-forward Students must compute what they did before the GRU existed; recurrent ones keep a
state per env that starts blank with every segment, and their update re-runs the GRU over the
rollout exactly as it acted."""

import json
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from corridor import corridor_domain
from cue import cue_domain
from lsts_jax.config import ConfigError, parse_config
from lsts_jax.episodes import GraphView, MachineView, Plan
from lsts_jax.spec import compile_spec
from lsts_jax.student.networks import membership
from lsts_jax.student.ppo import PPOConfig, Student
from lsts_jax.student.qrm import QRMStudent

SMALL = PPOConfig(num_envs=8, rollout_len=16, updates_per_chunk=2, lr=1e-3, hidden=(16, 16))
GRU = PPOConfig(num_envs=8, rollout_len=16, hidden=(16,), recurrent=8)


def stack(tree, n):
    return jax.tree.map(lambda x: jnp.stack([x] * n), tree)


def chain(cfg, allocated=30, trainable=(False, True)):
    """A Student on the corridor's two-edge chain (mid_right, then right) and the plan that
    walks edge 0 and then edge 1, training `trainable`."""
    d = corridor_domain(length=9)
    view = GraphView(d, compile_spec("achieve mid_right ; achieve right", d.predicates),
                     allocated=allocated)
    probs = np.zeros((view.num_nodes, 2), np.float32)
    probs[0, 0] = probs[1, 1] = 1.0
    return Student(d, view, cfg), Plan(jnp.asarray(probs), jnp.array(trainable), jnp.int32(0))


def test_feed_forward_students_compute_what_they_did_before():
    """recurrent=0: a train chunk gives the numbers the code of commit d3f1aca (before the
    GRU) gave: bit-identical on the machine that made them (checked there over whole carries
    and statistics of LSTS, LFS and QRM Students, train and evaluation chunks), float32
    rounding elsewhere."""
    st, plan = chain(SMALL)
    assert st.net.state_size == 0
    plans = stack(plan, 2)
    carry = st.init_trials(jax.random.split(jax.random.PRNGKey(11), 2), plans)
    assert carry.rnn_state.shape == (2, 8, 0)
    carry, train = st.compiled_chunk(True)(carry, plans)
    params = sum(np.asarray(x, np.float64).reshape(2, 2, -1).sum(-1)
                 for x in jax.tree.leaves(carry.params))          # [trial, policy]
    tol = dict(rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(train.return_sum, [[3.47, 3.6400001], [1.2299999, 0.0]], **tol)
    np.testing.assert_allclose(params, [[-3.3686099, 12.4406337], [-17.7401481, -21.0841586]],
                               **tol)


@pytest.fixture(scope="module")
def gru_chain():
    """A GRU Student on the chain, short segments (6 steps), both edges trainable: (student,
    plan, one trial's stacked parameters, its carry)."""
    st, plan = chain(GRU, allocated=6, trainable=(True, True))
    params = jax.tree.map(lambda x: x[0], st.init_params(jax.random.PRNGKey(1)[None]))
    return st, plan, params, jax.jit(st.init)(jax.random.PRNGKey(0), plan, params)


def test_recurrent_state_is_blank_at_every_segment_start(gru_chain):
    """Stepping a chain walk: where an episode ended, or a segment succeeded and the next
    edge's policy takes over, the env's next state is zero; elsewhere it carries on. A new
    plan zeroes every state; the same plan keeps them."""
    st, plan, params, carry = gru_chain
    assert {"actor_gru", "critic_gru"} <= set(params["params"])       # one GRU per torso
    assert carry.rnn_state.shape == (8, 2 * 8) and not carry.rnn_state.any()
    step = jax.jit(lambda m, s, h, k: st._env_step(st._acting(params, plan), plan, m, s, h, k))
    memory, slots, state = carry.memory, carry.slots, carry.rnn_state
    seen = {"episode": 0, "next edge": 0, "goes on": 0}
    for k in jax.random.split(jax.random.PRNGKey(2), 40):
        memory, nxt, state, trans = step(memory, slots, state, k)
        blank = ~np.asarray(state).any(-1)
        ended = np.asarray(trans["episode_done"])
        handed = np.asarray(trans["success"]) & ~ended
        assert blank[ended].all() and blank[handed].all()
        assert (np.asarray(nxt.edge)[handed] != np.asarray(slots.edge)[handed]).all()
        assert not blank[~ended & ~handed].any()
        seen["episode"] += ended.sum()
        seen["next edge"] += handed.sum()
        seen["goes on"] += (~ended & ~handed).sum()
        slots = nxt
    assert min(seen.values()) > 0, seen
    carry = carry.replace(slots=slots, rnn_state=state)
    other = plan.replace(trainable=jnp.array([False, True]))
    restart = jax.jit(st.restart_if_replanned)
    assert not restart(carry, other).rnn_state.any()
    np.testing.assert_array_equal(restart(carry, plan).rnn_state, state)


def test_the_update_replays_the_rollout_through_time(gru_chain):
    """With the rollout's parameters, the loss's forward pass (the GRU re-run along whole env
    sequences from the rollout's first states, with its resets) gives the rollout's own
    log-probabilities and values, minibatch by minibatch of whole env sequences; the rollout
    starts mid-episode (non-zero states) and crosses chain hand-overs and resets."""
    st, plan, params, carry = gru_chain
    rollout = jax.jit(st.rollout)
    memory, slots, first, _ = rollout(params, plan, carry.memory, carry.slots, carry.rnn_state,
                                      jax.random.PRNGKey(3))
    assert np.asarray(first).any()
    *_, traj = rollout(params, plan, memory, slots, first, jax.random.PRNGKey(4))
    assert np.asarray(traj["reset"]).any() and not np.asarray(traj["reset"]).all()
    names = ("grid", "extra", "policy", "action", "learn")
    data, units = st._minibatch_source({k: traj[k] for k in names}, traj, first)
    assert units == GRU.num_envs and data["grid"].shape[:2] == (GRU.num_envs, GRU.rollout_len)
    ids, valid, _ = st._learners(st.view.trainable(plan))
    chosen = jax.tree.map(lambda p: p[ids], params)
    env_major = lambda x: np.asarray(jnp.swapaxes(x, 0, 1))  # noqa: E731
    forward = jax.jit(st._forward)
    for envs in np.array([[5, 2, 7, 0], [1, 3, 6, 4]]):
        batch = jax.tree.map(lambda x: x[envs], data)
        flat = st._samples(batch)
        member = membership(ids, valid, flat["policy"]) * flat["learn"]
        logits, value = forward(chosen, batch, member)
        logp = st.dist.log_prob(logits, flat["action"])
        np.testing.assert_allclose(logp, env_major(traj["logp"])[envs].reshape(-1),
                                   rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(value, env_major(traj["value"])[envs].reshape(-1),
                                   rtol=1e-5, atol=1e-6)


# ---------------------------------------------------------------- the memory task
CUE = PPOConfig(num_envs=16, rollout_len=32, updates_per_chunk=4, lr=3e-3, hidden=(32,))
CHUNKS = 6


def cue_student(recurrent):
    """LFS-style whole-task episodes (MachineView) on the cue task with a 4-step delay."""
    d = cue_domain(delay=4)
    view = MachineView(d, compile_spec(d.spec, d.predicates), horizon=10, machine_in_obs=False)
    st = Student(d, view, PPOConfig(**{**CUE.to_dict(), "recurrent": recurrent}))
    return st, stack(Plan(jnp.zeros((1, 1)), jnp.array([True]), jnp.int32(0)), 2)


def train(st, plans, chunk, keys):
    carry = st.init_trials(keys, plans)
    history = []
    for _ in range(CHUNKS):
        carry, stats = chunk(carry, plans)
        history.append(jax.device_get(stats))
    return carry, history


@pytest.fixture(scope="module")
def cue_runs():
    """{recurrent: (student, plans, compiled chunk, carry, per-chunk stats)} for GRU and MLP,
    two trials each, seeds 0 and 1."""
    runs = {}
    for recurrent in (16, 0):
        st, plans = cue_student(recurrent)
        chunk = st.compiled_chunk()
        keys = jax.random.split(jax.random.PRNGKey(0), 2)
        runs[recurrent] = (st, plans, chunk, keys) + train(st, plans, chunk, keys)
    return runs


def success(stats):
    return stats.episode_successes / stats.episodes          # [trial]


def test_a_gru_remembers_the_cue_a_feed_forward_policy_cannot(cue_runs):
    gru, mlp = (success(cue_runs[r][-1][-1]) for r in (16, 0))
    print(f"cue task, last chunk's success: GRU {gru}, MLP {mlp}")
    assert gru.min() >= 0.9
    assert 0.4 <= mlp.min() and mlp.max() <= 0.6


def test_recurrent_trials_are_reproducible_and_independent_of_their_batch(cue_runs):
    """Under jit(vmap) over trials: the same seeds give the same numbers, and swapping the two
    trials' keys swaps their results."""
    st, plans, chunk, keys, carry, history = cue_runs[16]
    again, history2 = train(st, plans, chunk, keys)
    for x, y in zip(jax.tree.leaves((history, carry.params, carry.rnn_state)),
                    jax.tree.leaves((history2, again.params, again.rnn_state))):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    swapped, history3 = train(st, plans, chunk, keys[::-1])
    for x, y in zip(jax.tree.leaves((history, carry.params)),
                    jax.tree.leaves((history3, swapped.params))):
        np.testing.assert_allclose(np.asarray(x), np.asarray(y)[::-1], rtol=1e-5, atol=1e-6)


# ---------------------------------------------------------------- configuration and the CLI
def test_recurrent_options():
    cfg, _ = parse_config(["--recurrent", "32", "--num-envs", "8", "--minibatches", "4"])
    assert cfg.ppo().recurrent == 32 and cfg.ppo().network == "mlp [64, 64] gru 32"
    assert PPOConfig(recurrent=8, shared_torso=True).network == "mlp [64, 64] gru 8 shared"
    assert parse_config([])[0].ppo() == PPOConfig()
    refused = {("--student", "her"): "HER student has no recurrent",
               ("--method", "qrm"): "QRM relabels single steps",
               ("--num-envs", "6", "--minibatches", "4"): "must divide num_envs"}
    for args, message in refused.items():
        with pytest.raises(ConfigError, match=message):
            parse_config(["--recurrent", "8", *args])
    d = corridor_domain()
    view = MachineView(d, compile_spec("achieve left ; achieve right", d.predicates),
                       machine_in_obs=False, policy_per_state=True)
    with pytest.raises(ValueError, match="QRM"):
        QRMStudent(d, view, GRU)


@pytest.mark.slow
def test_lsts_on_the_turtlebot_with_a_gru_from_the_command_line(tmp_path):
    """A tiny LSTS run (one trial, 5e3 interactions) with the camera and a GRU over a shared
    torso, end to end: 30 to 50 s on the 2-core CPU, nearly all of it compiling (`make
    test-slow`)."""
    args = ["--domain", "turtlebot", "--method", "lsts", "--recurrent", "32",
            "--shared-torso", "true", "--trials", "1",
            "--budget", "5e3", "--num-envs", "4", "--rollout-len", "16", "--minibatches", "2",
            "--epochs", "1", "--hidden", "32", "--window", "10", "--eval-episodes", "2",
            "--progress", "false", "--checkpoint-every", "0", "--out", str(tmp_path)]
    r = subprocess.run([sys.executable, "-m", "lsts_jax.run", *args], capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["settings"]["network"] == "mlp [32] gru 32 shared"
    assert s["interactions_mean"] >= 5e3 and s["eval_interactions_mean"] > 0
