#!/usr/bin/env python3
"""Urban PRM-RL edge validation speed, and torch's small-batch thread oversubscription.

    python tools/bench_urban_rollouts.py [--edges 100] [--rollouts 20] [--seed 0]
                                         [--agents net,shield] [--skip-threads]
                                         [--sections edges,threads,loop]
                                         [--loop-edges 16] [--loop-batched-edges 200]
                                         [--loop-lengths 20,60]

1. Edges: ``--edges`` candidate edges of 4-15 m in the shipped downtown scene (a free node,
   then a free end point at a random direction, mostly horizontal, and distance; seed
   ``--seed``), each validated by ``--rollouts`` rollouts with :class:`urban.prm_rl.UrbanRollout`
   (the rollout conditions' wind, gusts and noise, hand-over starts, pass-through arrivals,
   every state's swept whole vehicle checked against the scene). For each agent (``net``: the
   network alone, ``shield``: behind its swing shield) it prints seconds, edges/s, rollout
   steps and steps/s, the edges kept, and the scene check's share: seconds, microseconds per
   checked state, and the share of states that needed FCL. The hand-over pool (flown once per
   planner) is timed apart. Torch runs on one thread here, as the command line sets it.
2. Threads: the policy's forward pass (``TorchPolicy.act``) at batch sizes 1, 20, 400 and 4000,
   timed with torch's default thread count and with one thread, alone and while one busy
   process of this script spins on the other core (the contention of a shared 2-core machine).
   Then the same edge validation with the network alone at the default thread count, for the
   ratio the fix buys end to end.
3. Loop (``--sections loop``, not run by default): the batched validator against its per-edge
   peer on the SAME ``--loop-edges`` downtown candidate edges of ``--loop-lengths`` metres
   (PRM-RL's 60 m roadmap offers 20-60 m edges) with the same N (``--rollouts``), the same
   agent (the network with its chained-flight wrapper, no shield), the same rule, seed and
   hand-over pool: (a) :meth:`UrbanRollout.connect`, all rollouts of all edges stepped as one
   batch; (b) :func:`cargo_prm.peer_loop.per_edge_loop`: for each edge, its rollouts one at a
   time through the gymnasium env :class:`urban.edge_env.UrbanEdgeEnv` (a batch-1
   :class:`urban.prm_rl.SlungLoadBatch`: the same keyed noise, wind, gusts, starts, arrivals,
   time-outs and swept scene check) stepped with stable-baselines3's ``model.predict(obs,
   deterministic=True)`` (the shipped weights in an SB3 TD3 actor). Both are timed warm: the
   batched planner's second call (its first, cold call, with numba's and torch's first-call
   set-up, is printed beside it), the peer after one warm-up rollout, each with its hand-over
   pool, env and model made before the clock starts. The batched validator then also
   validates ``--loop-batched-edges`` edges drawn the same way (the loop's among them) in one
   call, the batch a roadmap build hands it; that row's edges/s ratio takes the loop's rate on
   its edges for all of them (the loop's time is linear in the edges), its steps/s ratio
   compares measured rates. Prints wall-clock and CPU seconds, edges/s, rollout steps/s, the
   ratios (by wall clock, and per CPU second, which the shared machine's load moves less),
   and whether the verdicts (and the kept edges' success counts and costs) are identical, in
   the small and in the large batch; exits 1 if not.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cargo_prm.peer_loop import per_edge_loop  # noqa: E402
from cargo_prm.torch_policy import single_thread_torch  # noqa: E402
from urban.prm_rl import RLPlannerConfig, UrbanRollout, load_agent  # noqa: E402
from urban.world import UrbanWorld  # noqa: E402


def candidate_edges(world, n: int, seed: int, lo: float = 4.0, hi: float = 15.0):
    """``n`` edges a -> b of ``lo``-``hi`` m with both ends free (scene ENU, m)."""
    rng = np.random.default_rng(seed)
    a_all, b_all = np.empty((0, 3)), np.empty((0, 3))
    while len(a_all) < n:
        a = world.space.sample(4 * n, rng)
        d = rng.normal(size=a.shape)
        d[:, 2] *= 0.2
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        b = a + d * rng.uniform(lo, hi, (len(a), 1))
        ok = world.checker.points_free(a) & world.checker.points_free(b) \
            & world.space.contains(b)
        a_all, b_all = np.concatenate([a_all, a[ok]]), np.concatenate([b_all, b[ok]])
    return a_all[:n], b_all[:n]


def validate(world, agent, a, b, rollouts: int, seed: int) -> dict:
    planner = UrbanRollout(world, agent, RLPlannerConfig(n_rollouts=rollouts, seed=seed))
    t0 = time.perf_counter()
    planner.pool  # noqa: B018 - flown once per planner, timed apart
    t_pool = time.perf_counter() - t0
    t0 = time.perf_counter()
    edges = planner.connect(a, b)
    sec = time.perf_counter() - t0
    c = planner.check.counts
    return {"seconds": sec, "pool_s": t_pool, "edges_per_s": len(a) / sec,
            "steps": planner.rollout_steps, "steps_per_s": planner.rollout_steps / sec,
            "kept": int(edges.ok.sum()), "check_s": c.seconds,
            "check_us_per_state": 1e6 * c.seconds / max(c.states, 1),
            "fcl_share": c.fcl_states / max(c.states, 1), "ok": edges.ok}


def _spin(stop) -> None:
    x = np.ones(256)
    while not stop.is_set():
        x = np.sqrt(x * 1.0000001)


def time_policy(policy, batch: int, repeats: int) -> float:
    obs = np.random.default_rng(0).normal(size=(batch, 18)).astype(np.float32)
    policy.act(obs)
    t0 = time.perf_counter()
    for _ in range(repeats):
        policy.act(obs)
    return (time.perf_counter() - t0) / repeats


def thread_table(policy, default: int) -> list[tuple]:
    """Per-call times of ``policy.act`` at ``default`` threads and at 1, idle and contended."""
    import torch

    rows = []
    for contended in (False, True):
        stop = mp.Event()
        proc = None
        if contended:
            proc = mp.Process(target=_spin, args=(stop,), daemon=True)
            proc.start()
            time.sleep(0.5)
        try:
            for batch in (1, 20, 400, 4000):
                reps = 400 if batch <= 20 else 60 if batch <= 400 else 15
                per = {}
                for threads in (default, 1):
                    torch.set_num_threads(threads)
                    per[threads] = time_policy(policy, batch, reps)
                rows.append((contended, batch, default, per[default], per[1]))
        finally:
            stop.set()
            if proc is not None:
                proc.join(5)
    torch.set_num_threads(1)
    return rows


def main() -> int:
    import torch

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--edges", type=int, default=100)
    parser.add_argument("--rollouts", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--agents", default="net,shield")
    parser.add_argument("--skip-threads", action="store_true",
                        help="leave out the threads section")
    parser.add_argument("--sections", default="edges,threads",
                        help="comma-separated sections: edges, threads, loop (batched against "
                             "the per-edge gym + SB3 loop; default: edges,threads)")
    parser.add_argument("--loop-edges", type=int, default=16,
                        help="edges of the loop section (the per-edge peer is slow)")
    parser.add_argument("--loop-batched-edges", type=int, default=200,
                        help="the batched validator also validates this many edges (the "
                             "loop's among them) in one call: a roadmap build's batch")
    parser.add_argument("--loop-lengths", default="20,60",
                        help="shortest,longest edge of the loop section, m (default 20,60)")
    args = parser.parse_args()
    sections = set(args.sections.split(","))
    if args.skip_threads:
        sections.discard("threads")
    default_threads = torch.get_num_threads()
    world = UrbanWorld.load("downtown")
    single_thread_torch()
    code = bench_loop(world, args) if "loop" in sections else 0
    if "edges" not in sections and "threads" not in sections:
        return code
    a, b = candidate_edges(world, args.edges, args.seed)
    length = np.linalg.norm(b - a, axis=1)
    print(f"downtown: {len(a)} candidate edges of {length.min():.1f}-{length.max():.1f} m "
          f"(mean {length.mean():.1f}), {args.rollouts} rollouts each, seed {args.seed}")
    results = {}
    agents = args.agents.split(",") if "edges" in sections else []
    if agents:
        print("| agent | torch threads | seconds | edges/s | rollout steps | steps/s | kept | "
              "scene check s | us/state | states to FCL | hand-over pool s |")
        print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for name in agents:
        agent = load_agent(shield=name == "shield")
        r = validate(world, agent, a, b, args.rollouts, args.seed)
        results[name] = r
        print(f"| {name} | 1 | {r['seconds']:.1f} | {r['edges_per_s']:.2f} | {r['steps']:,} | "
              f"{r['steps_per_s']:,.0f} | {r['kept']} | {r['check_s']:.2f} | "
              f"{r['check_us_per_state']:.1f} | {r['fcl_share']:.2%} | {r['pool_s']:.1f} |",
              flush=True)
    if "threads" not in sections:
        return code
    policy = load_agent(shield=False)
    print(f"\npolicy forward pass (TorchPolicy.act), ms per call; torch default "
          f"{default_threads} threads vs 1:")
    print("| other core | batch | default threads ms | 1 thread ms | ratio |")
    print("|---|---:|---:|---:|---:|")
    for contended, batch, _, t_def, t_one in thread_table(policy, default_threads):
        print(f"| {'busy' if contended else 'idle'} | {batch} | {t_def * 1e3:.3f} | "
              f"{t_one * 1e3:.3f} | {t_def / t_one:.1f}x |", flush=True)
    # end to end, alternating the thread counts (the machine's load drifts): a small batch
    # (the query's attach edges: 5 edges x 4 rollouts) and the whole set
    print(f"\nedge validation with the network alone, best of 2 alternating runs, torch "
          f"{default_threads} threads vs 1:")
    print("| edges x rollouts | default threads s | 1 thread s | ratio |")
    print("|---|---:|---:|---:|")
    for m, n in ((5, 4), (len(a), args.rollouts)):
        best = {default_threads: np.inf, 1: np.inf}
        verdicts = {}
        for _ in range(2):
            for threads in (default_threads, 1):
                torch.set_num_threads(threads)
                r = validate(world, policy, a[:m], b[:m], n, args.seed)
                best[threads] = min(best[threads], r["seconds"] + r["pool_s"])
                verdicts[threads] = r["ok"]
        print(f"| {m} x {n} | {best[default_threads]:.2f} | {best[1]:.2f} | "
              f"{best[default_threads] / best[1]:.1f}x |", flush=True)
        if not np.array_equal(verdicts[default_threads], verdicts[1]):
            print("WARNING: verdicts differ between thread counts")
    torch.set_num_threads(1)
    return code


def _timed(fn, *args):
    """``fn(*args)``, (wall-clock s, this process's CPU s)."""
    t0, c0 = time.perf_counter(), time.process_time()
    out = fn(*args)
    return out, (time.perf_counter() - t0, time.process_time() - c0)


def bench_loop(world, args) -> int:
    """Section 3 (module docstring): batched against the per-edge gym + SB3 loop."""
    from urban.edge_env import peer

    lo, hi = (float(x) for x in args.loop_lengths.split(","))
    k = args.loop_edges
    big_a, big_b = candidate_edges(world, max(k, args.loop_batched_edges), args.seed + 3, lo, hi)
    a, b = big_a[:k], big_b[:k]
    length = np.linalg.norm(b - a, axis=1)
    big_len = np.linalg.norm(big_b - big_a, axis=1)
    net = load_agent(shield=False)
    config = RLPlannerConfig(n_rollouts=args.rollouts, seed=args.seed)
    planner = UrbanRollout(world, net, config)
    n = config.n_rollouts
    t0 = time.perf_counter()
    planner.pool  # noqa: B018 - the hand-over pool, flown once per planner, not timed
    t_pool = time.perf_counter() - t0
    print(f"== loop: downtown, {len(a)} candidate edges of {length.min():.1f}-"
          f"{length.max():.1f} m (mean {length.mean():.1f}; asked {lo:g}-{hi:g} m), N = {n}, "
          f"threshold {config.threshold}, seed {args.seed}; agent {net.name} (the network "
          f"with its chained-flight wrapper, no shield); hand-over pool {t_pool:.1f} s "
          "(not timed)", flush=True)
    cold, t_cold = _timed(planner.connect, a, b)
    planner.rollout_steps = 0
    batched, t_batch = _timed(planner.connect, a, b)
    steps_batch = planner.rollout_steps
    if not (np.array_equal(cold.ok, batched.ok) and np.array_equal(cold.cost, batched.cost)):
        print("the cold and warm batched calls disagree", file=sys.stderr)
        return 1
    big = None
    if len(big_a) > k:
        planner.rollout_steps = 0
        big, t_big = _timed(planner.connect, big_a, big_b)
        steps_big = planner.rollout_steps
    env, model = peer(planner, net)
    wa, wb = candidate_edges(world, 1, args.seed + 4, lo, hi)
    per_edge_loop(env, model, wa, wb, config.seed, 1, 1)  # warm-up rollout, not timed
    loop, t_loop = _timed(per_edge_loop, env, model, a, b, config.seed, n,
                          planner.min_successes())
    loop_ok = (length <= planner.max_distance) & planner.accept(loop.wins)
    rate_loop, cpu_rate_loop = loop.steps / t_loop[0], loop.steps / t_loop[1]
    print("| validator | edges | kept | seconds | CPU s | edges/s | rollout steps | steps/s | "
          "ratio, edges/s | ratio, steps/s | ratio, steps per CPU s |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    print(f"| per-edge gym env + SB3 predict, warm | {k} | {int(loop_ok.sum())} | "
          f"{t_loop[0]:.2f} | {t_loop[1]:.2f} | {k / t_loop[0]:.3f} | {loop.steps:,} | "
          f"{rate_loop:,.0f} | 1x | 1x | 1x |")
    rows = [("batched UrbanRollout.connect, warm, the same edges", batched, t_batch,
             steps_batch),
            ("batched, cold (first call of the process), the same edges", cold, t_cold, None)]
    if big is not None:
        rows.append((f"batched, warm, {len(big_a)} edges ({big_len.min():.0f}-"
                     f"{big_len.max():.0f} m, mean {big_len.mean():.1f}; the loop's {k} among "
                     "them)", big, t_big, steps_big))
    for name, res, (secs, cpu), steps in rows:
        m = len(res.ok)
        edge_ratio = (m / secs) / (k / t_loop[0])
        step_txt = ("| | | {edge_ratio:.0f}x | | |" if steps is None else
                    f"| {steps:,} | {steps / secs:,.0f} | {edge_ratio:.0f}x | "
                    f"{steps / secs / rate_loop:.0f}x | {steps / cpu / cpu_rate_loop:.0f}x |")
        print(f"| {name} | {m} | {int(res.ok.sum())} | {secs:.2f} | {cpu:.2f} | "
              f"{m / secs:.3f} {step_txt.format(edge_ratio=edge_ratio)}")
    code = 0
    for label, got in (("the same edges", batched), ("in the large batch", big)):
        if got is None:
            continue
        ok = got.ok[:k]
        wins = np.rint(got.success_rate[:k] * n).astype(np.int64)
        same = ok == loop_ok
        kept = ok & loop_ok
        same_kept = (np.array_equal(wins[kept], loop.wins[kept])
                     and np.array_equal(got.cost[:k][kept], loop.cost()[kept]))
        print(f"verdicts, loop vs batched {label}: identical on {int(same.sum())} of {k} edges "
              f"({int(ok.sum())} kept by the batch, {int(loop_ok.sum())} by the loop); the kept "
              f"edges' success counts and mean flight times identical: {same_kept}")
        for i in np.flatnonzero(~same):
            print(f"  edge {i} ({length[i]:.1f} m): batch {wins[i]}/{n}, loop "
                  f"{loop.wins[i]}/{loop.rollouts[i]} run")
        code = code or int(not (same.all() and same_kept))
    if big is not None:
        print(f"(the {len(big_a)}-edge row's edges/s ratio takes the loop's rate on its {k} "
              "edges for all of them: the loop's time is linear in the edges, one after the "
              "other; its steps/s ratios compare measured rates; CPU s: this process's CPU "
              "time, which the other jobs' load moves less than the wall clock)")
    print(f"1-minute load average after: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores",
          flush=True)
    return code

if __name__ == "__main__":
    raise SystemExit(main())
