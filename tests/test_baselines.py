"""The baselines' mechanics on tiny inputs: DiRL's Dijkstra order and budgets, TSCL's choice by
|learning progress|, GSRS's potentials (host-side: no training), and each method end to end."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from benchmarks import same_policies
from corridor import corridor_domain
from lsts_jax.episodes import MachineView, Plan
from lsts_jax.student.ppo import PPOConfig
from lsts_jax.student.qrm import QRMStudent

from lsts_jax.config import parse_config
from lsts_jax.domain import make_domain
from lsts_jax.shaping import distance_potential, value_potential
from lsts_jax.spec import compile_spec
from lsts_jax.teacher.base import ChunkResult
from lsts_jax.teacher.dirl import DiRLTeacher
from lsts_jax.teacher.tscl import TSCLTeacher
from lsts_jax.trainer import run
from test_run import SMALL


@pytest.fixture
def compiled(grid_spec, grid_predicates):
    return compile_spec(grid_spec, grid_predicates)


def edge_id(graph, src, dst):
    return [i for i, e in enumerate(graph.edges) if (e.src, e.dst) == (src, dst)][0]


def chunk(k, edge, rate, n=100, steps=1000, window_rate=None):
    """A chunk in which `edge` finished n segments at success `rate` (its whole window at
    `window_rate`, default `rate`)."""
    seg, succ = np.zeros(k), np.zeros(k)
    seg[edge], succ[edge] = n, rate * n
    window = np.zeros((k, 100), bool)
    window[edge, :int(round(100 * (rate if window_rate is None else window_rate)))] = True
    count = np.zeros(k, int)
    count[edge] = n
    return ChunkResult(seg, succ, succ * 0.5, window, count, n, 0, steps)


def finish_edge(t, rate, steps):
    """Train the current edge for `steps` interactions, then evaluate it at `rate`."""
    e = t.edge
    while t.edge == e and t.phase == "train":
        t.observe(chunk(len(t.g.edges), e, 0.0, steps=steps))
    assert t.phase == "eval"
    t.observe(chunk(len(t.g.edges), e, rate, n=t.eval_segments))


def test_dirl_settles_nodes_in_dijkstra_order(compiled):
    g = compiled.graph
    t = DiRLTeacher(g, edge_budget=3000, eval_segments=50, reset_mode="chain")
    rates = {(0, 1): 0.9, (0, 2): 0.5, (1, 3): 0.2, (2, 3): 0.9, (3, 4): 0.95}
    trained = []
    while not t.done:
        e = g.edges[t.edge]
        # what a checkpoint may store as it began (trainer.py): exactly the edges whose
        # training is over, every one of which no later plan trains
        assert t.frozen() == sorted(edge_id(g, *x) for x in trained)
        trained.append((e.src, e.dst))
        plan = t.plan()
        assert plan.trainable[t.edge] and plan.start_node == 0   # chain: walk from S0
        t.observe(chunk(len(g.edges), t.edge, 0.0, steps=3000))  # the whole fixed budget
        assert t.phase == "eval" and t.frozen() == sorted(edge_id(g, *x) for x in trained)
        assert not t.plan().trainable.any()
        finish_edge(t, rates[e.src, e.dst], steps=1000)
    # q1 (cost -log .9) settles before q2 (-log .5); q3 is reached cheapest through q2 (.45 >
    # .18) although q1's edge to it was trained first
    assert t.settled == [0, 1, 2, 3, 4]
    assert trained == [(0, 1), (0, 2), (1, 3), (2, 3), (3, 4)]
    assert t.converged and [(g.edges[i].src, g.edges[i].dst) for i in t.path] == \
        [(0, 2), (2, 3), (3, 4)]
    # every edge: one training chunk of the fixed budget + 1 evaluation chunk, all counted
    assert t.interactions == 5 * (3000 + 1000)


def test_dirl_an_edge_that_never_succeeds_reaches_nothing(compiled):
    """-log 0 is infinite: with both edges into q3 at zero success, no route reaches the final
    node, and the run ends with the heap empty rather than on a path that never succeeds."""
    g = compiled.graph
    t = DiRLTeacher(g, edge_budget=3000, eval_segments=50, reset_mode="chain")
    rates = {(0, 1): 0.9, (0, 2): 0.5, (1, 3): 0.0, (2, 3): 0.0}
    while not t.done:
        e = g.edges[t.edge]
        finish_edge(t, rates[e.src, e.dst], steps=1000)
    assert t.settled == [0, 1, 2] and not t.converged and t.path == []
    assert t.summary()["p_hat"] == {"0->1": 0.9, "0->2": 0.5, "1->3": 0.0, "2->3": 0.0}


def test_dirl_the_edge_budget_caps_an_evaluation_that_never_arrives(compiled):
    """An evaluation whose rollouts never reach the edge's source finishes no segment; the edge
    budget ends it (p_hat 0) instead of letting it spend the rest of the run's budget."""
    g = compiled.graph
    t = DiRLTeacher(g, edge_budget=3000, eval_segments=50, reset_mode="chain")
    first = t.edge
    for _ in range(3):
        t.observe(chunk(len(g.edges), first, 0.0, steps=1000))
    assert t.phase == "eval"
    for _ in range(3):
        assert t.edge == first
        t.observe(chunk(len(g.edges), first, 0.0, n=0, steps=1000))
    assert t.edge != first and t.p_hat[first] == 0.0 and t.interactions == 6000


@pytest.mark.parametrize("capped", [None, (3, 4), (0, 1)])
def test_dirl_c_converges_only_when_every_path_edge_passed_the_test(compiled, capped):
    """DiRL^c's criterion is the LSTS test: an edge on the answer path that the cap stopped
    leaves the run unconverged; a capped edge off the path (q0 -> q1 here) does not matter."""
    g = compiled.graph
    t = DiRLTeacher(g, edge_budget=3000, convergent=True, eval_segments=50, reset_mode="chain")
    rates = {(0, 1): 0.9, (0, 2): 0.5, (1, 3): 0.2, (2, 3): 0.9, (3, 4): 0.95}
    while not t.done:
        e = g.edges[t.edge]
        if (e.src, e.dst) == capped:
            finish_edge(t, rates[e.src, e.dst], steps=1000)   # trains at 0 %: the cap stops it
        else:
            t.observe(chunk(len(g.edges), t.edge, 0.95))       # passes the test at once
            t.observe(chunk(len(g.edges), t.edge, rates[e.src, e.dst], n=t.eval_segments))
    assert [(g.edges[i].src, g.edges[i].dst) for i in t.path] == [(0, 2), (2, 3), (3, 4)]
    assert t.converged == (capped != (3, 4))
    assert t.summary()["capped"] == ([] if capped is None else [f"{capped[0]}->{capped[1]}"])


def test_dirl_c_stops_an_edge_at_convergence_and_walks_the_parent_route(compiled):
    g = compiled.graph
    t = DiRLTeacher(g, edge_budget=1e9, convergent=True, eval_segments=50, reset_mode="chain")
    first = t.edge
    t.observe(chunk(len(g.edges), first, 0.5))
    assert t.phase == "train"                              # 50 % over the window: not yet
    t.observe(chunk(len(g.edges), first, 0.95))
    assert t.phase == "eval"
    plan = t.plan()
    assert not plan.trainable.any()                        # evaluation rollouts train nothing
    t.observe(chunk(len(g.edges), first, 0.95, n=50))
    assert t.edge != first and first in t.p_hat
    # after q0's edges, training an edge out of q1 walks q0 -> q1 first
    t.observe(chunk(len(g.edges), t.edge, 0.95))
    t.observe(chunk(len(g.edges), t.edge, 0.5, n=50))
    out_of_1 = t.plan()
    walk = np.flatnonzero(out_of_1.edge_probs.max(0))
    assert edge_id(g, 0, 1) in walk and out_of_1.trainable[t.edge]


def test_tscl_picks_the_largest_absolute_slope(compiled):
    g = compiled.graph
    t = TSCLTeacher(g, 0, variant="window", epsilon=0.0)
    k = len(g.edges)
    rising, falling = edge_id(g, 0, 1), edge_id(g, 0, 2)
    for x in (0.1, 0.2, 0.3):
        t.edge = rising
        t.observe(chunk(k, rising, x))
    for x in (0.9, 0.6, 0.3):
        t.edge = falling
        t.observe(chunk(k, falling, x))
    assert t.q[rising] == pytest.approx(0.1) and t.q[falling] == pytest.approx(-0.3)
    assert t.edge == falling                               # |-0.3| > |0.1|: forgetting counts
    t.q[:] = 0.0
    t.q[rising] = 0.5
    assert t._choose() == rising


def test_tscl_online_update_and_stop_on_a_learned_path(compiled):
    g = compiled.graph
    t = TSCLTeacher(g, 0, variant="online", epsilon=0.0, alpha=0.1)
    e = edge_id(g, 0, 2)
    t.edge = e
    t.observe(chunk(len(g.edges), e, 0.4))
    assert t.q[e] == pytest.approx(0.1 * 0.4)
    for src, dst in ((0, 2), (2, 3), (3, 4)):
        t.edge = edge_id(g, src, dst)
        t.observe(chunk(len(g.edges), t.edge, 0.97))   # each edge's window is remembered
    assert t.converged and [(g.edges[i].src, g.edges[i].dst) for i in t.path] == \
        [(0, 2), (2, 3), (3, 4)]


def test_tscl_state_leaves_out_the_paths_and_resumes(compiled):
    g = compiled.graph
    t = TSCLTeacher(g, 4, variant="online", epsilon=0.3)
    for x in (0.2, 0.5):
        t.observe(chunk(len(g.edges), t.edge, x))
    state = t.state_dict()
    assert not {"g", "paths", "on_path"} & set(state)       # rebuilt from the graph
    u = TSCLTeacher(g, 99, variant="online", epsilon=0.3)
    u.load_state_dict(state)
    assert u.paths == t.paths and (u.on_path == t.on_path).all()
    for x in (0.6, 0.97, 0.97):
        a, b = chunk(len(g.edges), t.edge, x), chunk(len(g.edges), u.edge, x)
        t.observe(a)
        u.observe(b)
        assert u.edge == t.edge and (u.q == t.q).all()


def test_gsrs_potentials_grow_toward_acceptance(compiled):
    rm = compiled.reward_machine
    d = distance_potential(rm, kappa=2.0)
    assert d[rm.accepting[0]] == 0.0 and d[rm.sink] == -2.0 * (rm.distance[
        rm.distance < rm.num_states].max() + 1)
    assert d[rm.initial] == -2.0 * rm.distance[rm.initial]
    v = value_potential(rm, gamma=0.9)
    assert v[rm.accepting[0]] == 0.0 and v[rm.sink] == 0.0
    # one step from acceptance is worth 1, each further step a factor 0.9
    for u in range(rm.num_states):
        if u != rm.sink and u not in rm.accepting:
            assert v[u] == pytest.approx(0.9 ** (rm.distance[u] - 1))


def test_qrm_trains_heads_that_never_acted():
    """Counterfactual relabelling: in a chunk where episodes never leave the machine's first
    state (the horizon ends them first), the head of the second state still learns, and its
    targets credit the step where its own acceptance would have happened."""
    d = corridor_domain(length=9)
    compiled = compile_spec("achieve mid_right ; achieve right", d.predicates)
    view = MachineView(d, compiled, horizon=2, machine_in_obs=False, policy_per_state=True)
    st = QRMStudent(d, view, PPOConfig(num_envs=8, rollout_len=16))
    plans = jax.tree.map(lambda x: jnp.stack([x]), Plan(
        jnp.zeros((1, view.num_policies)), jnp.ones(view.num_policies, bool), jnp.int32(0)))
    carry = st.init_trials(jax.random.split(jax.random.PRNGKey(0), 1), plans)
    before = jax.device_get(carry.params)
    carry, stats = st.compiled_chunk()(carry, plans)
    after = jax.device_get(carry.params)
    rm = compiled.reward_machine
    second = int(rm.delta[rm.initial, 1 << d.predicates.index("mid_right")])
    assert stats.segments[0, second] == 0                  # the second head never acted
    for a, b in zip(jax.tree.leaves(before), jax.tree.leaves(after)):
        assert not np.array_equal(a[0, second], b[0, second])
        np.testing.assert_array_equal(a[0, rm.accepting[0]], b[0, rm.accepting[0]])


@pytest.mark.parametrize("method, options, policies, reward", [
    ("dirl_c", [], "per_edge", "sparse"),
    ("dirl", ["--edge-reward", "dense"], "per_edge", "dense"),
    ("dirl", ["--reset-mode", "reached", "--reached-buffer", "16"], "per_edge", "sparse"),
    ("tscl", [], "shared", "sparse"),
    ("gsrs", [], None, None), ("qrm", [], None, None), ("rm_ppo", [], None, None)])
def test_method_runs_end_to_end(method, options, policies, reward, tmp_path):
    """Each method finishes a tiny run; summary.json names the Student's edge policies, the
    edge reward (None: whole-task methods) and reached mode's ring size (None in other modes),
    and the final evaluation walks edges (TSCL's shared network included: its answer path is
    evaluated edge by edge)."""
    cfg, _ = parse_config(SMALL + ["--method", method, "--out", str(tmp_path),
                                   "--budget", "4e4", "--edge-budget", "1e4",
                                   "--eval-segments", "20", "--reset-mode", "chain", *options])
    s = run(cfg)
    assert s["method"] == method and len(s["trials"]) == 2
    # a trial stops at convergence or at the budget; DiRL^c also when its answer path holds an
    # edge that the cap stopped (settled, but short of the convergence test)
    for t in s["trials"]:
        if t["interactions"] < 4e4 and not t["converged"]:
            assert method == "dirl_c" and {f"{a}->{b}" for a, b in t["path"]} & set(t["capped"])
    written = json.loads((tmp_path / "summary.json").read_text())
    assert written["method"] == method
    assert (written["settings"]["edge_policies"], written["settings"]["edge_reward"]) == \
        (policies, reward)
    assert written["settings"]["reached_buffer"] == (16 if "reached" in options else None)
    if policies:
        assert all(set(t["eval_policy_success"]) <= {"0->1", "1->2", "2->3"}
                   and "0->1" in t["eval_policy_success"] for t in s["trials"])


@pytest.mark.parametrize("domain, options, want", [
    ("gridworld", [], 500), ("search_rescue", [], 2500),
    ("search_rescue", ["--horizon", "50"], 50)])
def test_whole_task_horizon_covers_a_chain_of_sub_tasks(domain, options, want):
    """Whole-task methods get at least depth x allocated steps (search and rescue: 5 x 500)."""
    from lsts_jax.methods import whole_task_horizon

    cfg, _ = parse_config(["--domain", domain, "--method", "lfs", *options])
    d = make_domain(domain)
    assert whole_task_horizon(d, compile_spec(d.spec, d.predicates), cfg) == want


def test_lsts_and_dirl_c_train_alike_until_the_first_edge_converges(tmp_path):
    """On a one-path spec both Teachers ask for the same edge from the same start, and both
    methods share the Student, its keys and its counter: their chunks are the same, chunk for
    chunk, until LSTS's first edge converges (where DiRL^c begins to evaluate it), and that
    edge's policy, frozen from then on, stays the same bits in both (what
    benchmarks/same_policies.py reads from two runs' checkpoints). A gap between the two on
    such a spec is the Teachers' doing, or chance; never the Student's."""
    logs, summaries = {}, {}
    for method in ("lsts", "dirl_c"):
        cfg, _ = parse_config(SMALL + ["--method", method, "--out", str(tmp_path / method),
                                       "--budget", "1e4", "--checkpoint-every", "1"])
        summaries[method] = run(cfg)
        with open(tmp_path / method / "metrics.jsonl") as f:
            logs[method] = [json.loads(line) for line in f]

    def chunks(method, trial, upto):
        return [(r["edge"], r["interactions"], r["success"], r["episode_success"])
                for r in logs[method] if r["trial"] == trial and r["interactions"] <= upto]
    for trial, t in enumerate(summaries["lsts"]["trials"]):
        assert t["converged_at"], "the first edge should converge within the budget"
        first = min(t["converged_at"].values())
        same = chunks("lsts", trial, first)
        assert len(same) >= 2 and same == chunks("dirl_c", trial, first)
    rows = same_policies.compare(*(same_policies.load(str(tmp_path / m))
                                   for m in ("lsts", "dirl_c")))
    for trial, t in enumerate(summaries["lsts"]["trials"]):
        first = min(t["converged_at"], key=t["converged_at"].get)
        mine = {r["policy"]: r for r in rows if r["trial"] == trial}
        assert mine[first]["identical"] and mine[first]["steps"][0] > 0
    # the edges after it trained in other chunks: the tool sees them part
    assert not all(r["identical"] for r in rows)
