"""Monte Carlo evaluation of swing-free controllers on seeded random tasks (with noise and
wind), all tasks of a controller flown together as one batch.

Success follows the task's rules (the dwell rule for at-rest arrivals, the pass-through rule,
:mod:`urban.swingfree`); a bound violation is a swing past the bound at any physics step (5 ms),
a slack cable or a band crossing; a time-out is a flight that neither arrived nor violated
within the time limit. Time to goal is when the held stay in the success box began; residual
swing is the swing then."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from cargo_prm.progress import Progress, resolve
from urban.dynamics import QuadLoadParams
from urban.swingfree import SwingFreeSim, TaskConfig, Tasks


@dataclass
class ControllerResult:
    name: str
    success: np.ndarray  # bool (n,)
    violation: np.ndarray  # bool (n,)
    time_to_goal: np.ndarray  # s, NaN where not reached
    max_swing: np.ndarray  # rad, per flight
    residual_swing: np.ndarray  # rad at arrival, NaN where not reached
    step_s: float  # compute time per control step for one robot (s)
    batch_step_s: float  # compute time per control step for the whole batch (s)
    history: np.ndarray  # (steps, 2) distance to goal and swing of task 0
    solve_s: float | None = None  # mean solve time: per task (a planner), per step (the MPC)
    intervention_rate: float | None = None  # share of flying steps a shield's command replaced
    timeout: np.ndarray | None = None  # bool (n,): neither arrived nor violated in time
    band_violation: np.ndarray | None = None  # bool (n,): crossed the ceiling or the floor
    shield_stats: dict | None = None  # a shield's or the MPC's counts (``controller.stats()``)
    stats_key: str = "shield"  # the row's key for them

    def row(self, optimum: np.ndarray | None) -> dict:
        ok = self.success
        ratio = None
        if optimum is not None:
            both = ok & np.isfinite(optimum)
            if both.any():
                ratio = float(np.nanmean(self.time_to_goal[both] / optimum[both]))
        timeouts = 0 if self.timeout is None else int(self.timeout.sum())
        band = 0 if self.band_violation is None else int(self.band_violation.sum())
        return {
            "controller": self.name,
            "tasks": int(len(ok)),
            "success": float(ok.mean()),
            "violations": int(self.violation.sum()),
            "band_violations": band,
            "timeouts": timeouts,
            "max_swing_deg": float(np.degrees(self.max_swing.max())),
            "mean_max_swing_deg": float(np.degrees(self.max_swing.mean())),
            "residual_swing_deg": float(np.degrees(np.nanmean(self.residual_swing[ok])))
            if ok.any() else None,
            "time_to_goal_s": float(np.nanmean(self.time_to_goal[ok])) if ok.any() else None,
            "time_vs_optimum": ratio,
            "step_ms": self.step_s * 1e3,
            "solve_ms": None if self.solve_s is None else self.solve_s * 1e3,
            **({} if self.intervention_rate is None
               else {"shield_interventions": self.intervention_rate}),
            **({} if self.shield_stats is None else {self.stats_key: self.shield_stats}),
        }


def fly(controller, tasks: np.ndarray | Tasks, seed: int, task: TaskConfig,
        params: QuadLoadParams, progress: Progress | None = None) -> ControllerResult:
    """Fly every task of ``tasks`` (a :class:`urban.swingfree.Tasks`, or (n, 3) goal offsets
    for rest-to-rest flights from rest) with ``controller``, each starting at the origin.

    A controller with ``reset`` is told the tasks: a planner (with ``solve_times``) gets
    ``reset(index, tasks, progress=...)`` (or, for one that plans from rest only, the goal
    offsets), others ``reset(index, offsets)`` or ``reset()``. A controller with a ``live``
    attribute is given the (n,) mask of flights still under way before each step (the MPC
    solves for those only), and ``None`` before the single-robot timing. ``progress`` reports
    a planning controller's solves, then the control steps flown against the horizon (``time_limit /
    control_dt``; the batch ends sooner once every flight ended), with the simulated time (s)
    and the flights ended.
    """
    if not isinstance(tasks, Tasks):
        tasks = Tasks.at_rest(tasks)
    offsets = tasks.goals
    n = len(tasks)
    sim = SwingFreeSim(n, params, task)
    rng = np.random.default_rng(seed)
    obs = sim.reset(np.zeros((n, 3)), offsets, rng, tasks=tasks)
    solve_s = None
    if hasattr(controller, "reset"):
        if hasattr(controller, "solve_times"):  # a planner: one solve per task, reported
            given = tasks if getattr(controller, "takes_tasks", False) else offsets
            controller.reset(np.arange(n), given, progress=progress)
        else:
            try:
                controller.reset(np.arange(n), offsets)
            except TypeError:
                controller.reset()
    done = np.zeros(n, dtype=bool)
    success = np.zeros(n, dtype=bool)
    violation = np.zeros(n, dtype=bool)
    band = np.zeros(n, dtype=bool)
    timeout = np.zeros(n, dtype=bool)
    t_goal = np.full(n, np.nan)
    residual = np.full(n, np.nan)
    max_swing = sim.max_swing.copy()
    history = []
    act_time, calls = 0.0, 0
    shielded = hasattr(controller, "last_interventions")
    replaced, flying = 0, 0
    # the batch flies in lockstep and ends together: count control steps against the horizon
    # (the time limit), not flights ended, so the rate and ETA mean something (ETA: at most)
    horizon = int(np.ceil(task.time_limit / task.control_dt - 1e-9))
    with resolve(progress).task(f"{controller.name}: flying", total=horizon,
                                unit="steps") as flights:
        while not done.all():
            if hasattr(controller, "live"):  # a controller that skips ended flights
                controller.live = ~done
            t0 = time.perf_counter()
            actions = controller.act(obs)
            act_time += time.perf_counter() - t0
            calls += 1
            if shielded:  # count the steps of flights still under way only
                replaced += int(controller.last_interventions[~done].sum())
                flying += int((~done).sum())
            actions[done] = 0.0
            obs, _, ok, bad, trunc = sim.step(actions)
            live = ~done
            max_swing[live] = np.maximum(max_swing[live], sim.max_swing[live])
            new_ok, new_bad = ok & live, bad & live
            success |= new_ok
            violation |= new_bad
            band |= sim.band_violation & live
            t_goal[new_ok] = sim.arrival_time()[new_ok]
            residual[new_ok] = sim.entry_swing[new_ok]
            timeout |= trunc & live & ~new_ok & ~new_bad
            finished = new_ok | new_bad | (trunc & live)
            done |= finished
            flights.update(1, note=f"simulated {float(sim.t.max()):.1f} of "
                                   f"{task.time_limit:g} s, {int(done.sum())}/{n} flights ended")
            if not done[0] or not history:
                history.append((float(np.linalg.norm(offsets[0] - sim.state[0, :3])),
                                float(sim.residual_swing()[0])))
    if getattr(controller, "solve_times", None):
        solve_s = float(np.mean(controller.solve_times))
    stats = controller.stats() if hasattr(controller, "stats") else None  # before the timing
    if solve_s is None and stats and stats.get("mean_solve_ms") is not None:
        solve_s = stats["mean_solve_ms"] / 1e3  # a receding-horizon controller: per step
    if hasattr(controller, "live"):
        controller.live = None
    single = _single_robot_step_time(controller, obs[:1])
    return ControllerResult(controller.name, success, violation, t_goal, max_swing, residual,
                            single, act_time / max(calls, 1), np.asarray(history), solve_s,
                            replaced / max(flying, 1) if shielded else None, timeout, band,
                            stats, getattr(controller, "stats_key", "shield"))


def switch_states(n: int, task: TaskConfig, params: QuadLoadParams, rng: np.random.Generator,
                  hop: tuple[float, float] = (5.0, 20.0)) -> np.ndarray:
    """(n, 15) states as an executive leaves them at a waypoint switch, relative to the
    vehicle's position: the naive PD behind the swing shield (a model-based guidance law that
    depends on no trained weights) flies from rest towards a pass-through waypoint ``hop``
    metres away (uniform; direction as the task's goals) in ``task``'s noise and wind, and the
    state is taken at the control step it enters the waypoint's radius (the executive's
    switch). The few flights that never get there are flown again with fresh waypoints; where
    none of a round gets there (a time limit too short), :class:`InputError`."""
    from dataclasses import replace

    from urban.controllers import PDController
    from urban.shield import SwingShield

    chain = replace(task, pass_fraction=1.0, moving_fraction=0.0, min_distance=hop[0],
                    max_distance=hop[1], near_limit_fraction=0.0, dwell=0.0)
    out = np.empty((0, 15))
    while len(out) < n:
        m = n - len(out)
        sim = SwingFreeSim(m, params, chain)
        tasks = sim.draw_tasks(m, rng)
        obs = sim.reset(np.zeros((m, 3)), tasks.goals, rng, tasks=tasks)
        guide = SwingShield(PDController(a_max=chain.action_scale), params, chain)
        done = np.zeros(m, dtype=bool)
        caught = np.full((m, 15), np.nan)
        while not done.all():
            actions = guide.act(obs)
            actions[done] = 0.0
            obs, _, ok, bad, trunc = sim.step(actions)
            new = ok & ~done
            caught[new] = sim.state[new]
            done |= ok | bad | trunc
        got = caught[np.isfinite(caught[:, 0])]
        if not len(got):  # a time limit too short to reach any waypoint: no endless loop
            from cargo_prm.errors import InputError

            raise InputError(f"no flight reached a waypoint {hop[0]:g}-{hop[1]:g} m away "
                             f"within the task's {task.time_limit:g} s time limit, so there "
                             "are no waypoint-switch starts; give the task a longer time limit")
        got[:, 0:3] = 0.0
        out = np.concatenate([out, got])
    return out[:n]


def condition_tasks(n: int, task: TaskConfig, params: QuadLoadParams, seed: int,
                    switch_share: float = 0.5) -> Tasks:
    """The ``n`` tasks of seed ``seed`` in ``task``'s distribution; where the task starts in
    motion, the first ``switch_share`` of them start instead from :func:`switch_states`."""
    rng = np.random.default_rng(seed)
    tasks = SwingFreeSim(1, params, task).draw_tasks(n, rng)
    if task.moving_fraction > 0 and switch_share > 0:
        k = int(round(switch_share * n))
        tasks.states[:k] = switch_states(k, task, params, rng)
    return tasks


def _single_robot_step_time(controller, obs: np.ndarray, repeats: int = 200) -> float:
    if hasattr(controller, "trajectories"):  # the tracker's per-step cost for one robot
        saved = (controller.trajectories, controller.time)
        controller.trajectories, controller.time = saved[0][:1], saved[1][:1].copy()
    t0 = time.perf_counter()
    for _ in range(repeats):
        controller.act(obs)
    elapsed = (time.perf_counter() - t0) / repeats
    if hasattr(controller, "trajectories"):
        controller.trajectories, controller.time = saved
    return elapsed


def plot_flights(target, results: list[ControllerResult], dt: float, offset: np.ndarray,
                 bound: float) -> None:
    from cargo_prm.plotting import pyplot, save_png

    plt = pyplot()
    fig, (ax_d, ax_s) = plt.subplots(2, 1, figsize=(9, 6.5), dpi=100, sharex=True)
    for res in results:
        t = np.arange(1, len(res.history) + 1) * dt
        style = {"ls": "--"} if res.name.endswith("-net") else {}  # on top of its shielded twin
        ax_d.plot(t, res.history[:, 0], label=res.name, **style)
        ax_s.plot(t, np.degrees(res.history[:, 1]), label=res.name, **style)
    ax_s.axhline(np.degrees(bound), color="k", ls="--", lw=0.8, label="bound")
    ax_d.set_ylabel("distance to goal [m]")
    ax_s.set_ylabel("swing angle [deg]")
    ax_s.set_xlabel("time [s]")
    ax_d.set_title(f"typical flight to a goal {np.linalg.norm(offset):.1f} m away "
                   "(noise and wind on)")
    ax_d.legend()
    ax_s.legend()
    save_png(fig, target)


# Memory of one task while a batch flies, bytes: measured peak RSS growth per task at 50,000
# tasks was 1.5 kB (pd+shield) and 3.2 kB (rl: the 256-256 network's activations); mpc also
# keeps a 51-node trajectory per task (about 5 kB). 16 KiB leaves room for all of them.
TASK_BYTES = 16 * 1024


def check_batch_fits(n_tasks: int, limit: float | None = None) -> None:
    """Refuse (:class:`InputError`, with the estimate and the limit) a batch of ``n_tasks``
    flights that would not fit in the memory available (or ``limit`` bytes)."""
    from cargo_prm.memory import check_fits

    check_fits(float(n_tasks) * TASK_BYTES, f"flying {n_tasks:,} tasks as one batch",
               "use fewer --tasks", limit)
