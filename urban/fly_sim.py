"""``cargo-prm urban fly-sim``: the executive flies the swing-free agent along a mission's
route in simulation, with a telemetry CSV and a picture of path, altitude and swing.

The route is the mission's cruise part: the take-off item's point (the vehicle hovers there,
at rest, as the autopilot's take-off leaves it), then every waypoint (and hold) item in order;
the vertical take-off and landing columns are the autopilot's and are not flown here. The
executive (:class:`cargo_prm.executive.Executive`) switches to the next waypoint inside 1 m
(pass-through, the SITL's acceptance radius) and ends at the last one only when the simulator
reports an arrival at rest (0.5 m, 0.3 m/s, 3 degrees, held 1 s). Every control step of the
flight is checked against the scene for the whole vehicle, swung load included, and the
altitude band (:mod:`urban.rollout_checks`), with the PRM-RL rollouts' wind, gusts and noise
(:class:`urban.prm_rl.RolloutConditions`).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from cargo_prm.cli_args import (
    add_quiet_argument,
    non_negative_float,
    non_negative_int,
    positive_float,
    positive_int,
    vector,
)
from cargo_prm.errors import InputError

CSV_COLUMNS = ("run", "t_s", "leg", "x_m", "y_m", "z_m", "load_x_m", "load_y_m", "load_z_m",
               "height_m", "speed_mps", "swing_deg")


def register_fly_sim(sub) -> None:
    fly = sub.add_parser("fly-sim", help="fly a mission's route with the agent in simulation",
                         description="The executive flies the swing-free agent along the "
                         "waypoints of a mission file (pass-through switches, at rest at the "
                         "last one) in the scene, with wind, gusts and noise; writes a telemetry "
                         "CSV and a picture. Exit 0 when every run arrived, 1 otherwise.")
    fly.add_argument("mission", type=Path, help="mission file (.plan, .waypoints, .kml, "
                     ".geojson), e.g. written by cargo-prm urban plan --out")
    fly.add_argument("--scene", type=Path, help="scene the mission was planned in (default: "
                     "the shipped downtown)")
    fly.add_argument("--alt-band", type=vector(2, "MIN,MAX"), default=None,
                     help="allowed height above ground, metres (default: the mission's "
                     "geofence band, else 10,120)")
    fly.add_argument("--policy", type=Path,
                     help="policy stem (.pt + .json; default: the shipped TD3+BC policy)")
    fly.add_argument("--no-shield", action="store_true",
                     help="fly the policy network alone (default: behind its swing shield)")
    fly.add_argument("--runs", type=positive_int, default=1,
                     help="flights of the route, each with its own noise (default 1)")
    fly.add_argument("--seed", type=non_negative_int, default=0,
                     help="seed of the flights' wind, gusts and noise (default 0)")
    fly.add_argument("--wind", type=non_negative_float, default=None,
                     help="steady wind's largest speed, m/s (default 1.5)")
    fly.add_argument("--no-noise", action="store_true",
                     help="no wind, gusts, sensor or actuation noise (default: with)")
    fly.add_argument("--time-limit", type=positive_float, default=1800.0,
                     help="seconds after which a flight still under way is stopped "
                     "(default 1800)")
    fly.add_argument("--csv", type=Path, help="telemetry CSV, a row per run and control step "
                     "(default: none)")
    fly.add_argument("--plot", type=Path, help="picture of path, altitude and swing (.png; "
                     "default: none)")
    add_quiet_argument(fly)
    fly.set_defaults(handler=run_fly_sim)


def mission_route(world, mission) -> np.ndarray:
    """(p, 3) scene ENU waypoints of ``mission``'s cruise route (module docstring); refuses
    items outside the scene or in collision."""
    from cargo_prm.missions.model import ItemKind

    home = mission.home
    points = []
    for i, item in enumerate(mission.items):
        if item.kind not in (ItemKind.TAKEOFF, ItemKind.WAYPOINT, ItemKind.HOLD):
            continue
        p = world.geo_to_enu(np.array([item.lat, item.lon, home.alt_amsl + item.alt]))
        # a point on the scene's edge comes back from WGS84 a few nanometres outside it
        near = np.clip(p, world.space.low, world.space.high)
        if np.abs(near - p).max() < 1e-3:
            p = near
        if not world.space.contains(p[None])[0]:
            raise InputError(f"mission item {i + 1} ({item.kind.value}) lies outside the scene "
                             f"{world.scene.name} or its altitude band; fly the mission in the "
                             "scene it was planned in (--scene)")
        if points and np.linalg.norm(p - points[-1]) < 1e-6:
            continue  # a hold at the previous waypoint
        points.append(p)
    if len(points) < 2:
        raise InputError(f"mission {mission.name!r} has no route: it needs a take-off and at "
                         "least one waypoint")
    route = np.asarray(points)
    bad = np.flatnonzero(~world.checker.points_free(route))
    if bad.size:
        raise InputError(f"route point {bad[0] + 1} ({', '.join(f'{v:.1f}' for v in route[bad[0]])}"
                         ") is in collision or outside the altitude band of the scene")
    return route


class TelemetryRecorder:
    """A :class:`urban.prm_rl.SlungLoadBatch` that also records every control step of every
    robot (the executive drives it like the bare simulator), each flight's first failure
    cause and largest swing, and reports progress (``rows=False``: no telemetry rows)."""

    def __init__(self, sim, task=None, rows: bool = True) -> None:
        self.keep_rows = rows
        self.sim = sim
        self.ids = np.arange(sim.batch)
        self.leg = np.zeros(sim.batch, dtype=np.int64)
        self.rows: list[np.ndarray] = []
        self.task = task
        self.max_swing = np.zeros(sim.batch)
        self.cause = np.full(sim.batch, "", dtype=object)

    def __getattr__(self, name):
        return getattr(self.sim, name)

    def _record(self) -> None:
        pos, load = self.sim.positions(), self.sim.load_positions()
        g = self.sim.check.checker.scene.ground_z
        swing = np.rad2deg(self.sim.swing())
        self.max_swing[self.ids] = np.maximum(self.max_swing[self.ids], swing)
        if not self.keep_rows:
            return
        self.rows.append(np.column_stack([self.ids, self.sim.elapsed(), self.leg[self.ids] + 1,
                                          pos, load, pos[:, 2] - g, self.sim.speed(), swing]))

    def reset(self, *args, **kwargs):
        obs = self.sim.reset(*args, **kwargs)
        self._record()
        return obs

    def step(self, actions):
        obs, done, ok, bad = self.sim.step(actions)
        self._record()
        inner = self.sim.sim
        for flag, text in ((inner.swing_violation, "swing over the bound"),
                           (inner.band_violation | self.sim.out_of_band, "out of the band"),
                           (self.sim.collided, "collision with a building")):
            hit = flag & (self.cause[self.ids] == "")
            self.cause[self.ids[hit]] = text
        if self.task is not None:
            self.task.update(1, note=f"simulated {float(self.sim.elapsed().max()):.1f} s, "
                                     f"{len(self.ids)} flying")
        return obs, done, ok, bad

    def set_goals(self, index, goals):
        self.leg[self.ids[np.asarray(index, dtype=np.int64)]] += 1
        return self.sim.set_goals(index, goals)

    def select(self, keep) -> None:
        keep = np.flatnonzero(keep) if np.asarray(keep).dtype == bool else np.asarray(keep)
        self.sim.select(keep)
        self.ids = self.ids[keep]

    def table(self) -> np.ndarray:
        """(rows, len(CSV_COLUMNS)) telemetry, by run then time."""
        rows = np.concatenate(self.rows) if self.rows else np.empty((0, len(CSV_COLUMNS)))
        return rows[np.lexsort((rows[:, 1], rows[:, 0]))]


def write_telemetry(target: Path, table: np.ndarray) -> None:
    import io

    from cargo_prm.atomic import write_text_atomic

    buf = io.StringIO()
    buf.write(",".join(CSV_COLUMNS) + "\n")
    for row in table:
        buf.write(f"{int(row[0])},{row[1]:.2f},{int(row[2])},"
                  + ",".join(f"{v:.3f}" for v in row[3:]) + "\n")
    write_text_atomic(target, buf.getvalue())


def plot_telemetry(target: Path, world, route: np.ndarray, table: np.ndarray,
                   bound_deg: float, title: str) -> None:
    from matplotlib.collections import PolyCollection

    from cargo_prm.plotting import pyplot, save_png
    from urban.plot import _footprints

    plt = pyplot()
    fig = plt.figure(figsize=(11, 11), dpi=100)
    grid = fig.add_gridspec(3, 1, height_ratios=[2.2, 1, 1])
    top, alt, swing = (fig.add_subplot(grid[i]) for i in range(3))
    tris, heights = _footprints(world.checker)
    polys = PolyCollection(tris, array=heights, cmap="Greys", edgecolors="none")
    polys.set_clim(0.0, max(float(heights.max()) if len(heights) else 1.0, 1.0))
    top.add_collection(polys)
    top.plot(route[:, 0], route[:, 1], "o--", color="tab:red", lw=1, ms=3,
             label="route (waypoints)")
    g = world.scene.ground_z
    for run in np.unique(table[:, 0]).astype(int):
        rows = table[table[:, 0] == run]
        label = f"run {run}" if run < 5 else None
        line, = top.plot(rows[:, 3], rows[:, 4], lw=1.2, label=label)
        alt.plot(rows[:, 1], rows[:, 5] - g, color=line.get_color(), lw=1)
        alt.plot(rows[:, 1], rows[:, 8] - g, color=line.get_color(), lw=0.6, ls=":")
        swing.plot(rows[:, 1], rows[:, 11], color=line.get_color(), lw=1)
    pad = 20.0
    lo, hi = route[:, :2].min(axis=0) - pad, route[:, :2].max(axis=0) + pad
    top.set_xlim(lo[0], hi[0])
    top.set_ylim(lo[1], hi[1])
    top.set_aspect("equal")
    top.set_xlabel("east [m]")
    top.set_ylabel("north [m]")
    top.legend(loc="upper left", fontsize=8)
    top.set_title(title, fontsize=9)
    band = world.checker.band
    alt.axhspan(band.min_height, band.max_height, color="tab:green", alpha=0.06,
                label="altitude band")
    alt.set_ylabel("height above ground [m]\n(solid quadrotor, dotted load)")
    alt.legend(loc="upper right", fontsize=8)
    swing.axhline(bound_deg, color="tab:red", ls="--", lw=1, label=f"bound {bound_deg:g} deg")
    swing.set_xlabel("time [s]")
    swing.set_ylabel("swing [deg]")
    swing.set_ylim(bottom=0)
    swing.legend(loc="upper right", fontsize=8)
    save_png(fig, target)


def _band(args: argparse.Namespace, mission):
    """The altitude band: ``--alt-band``, else the mission's geofence band (metres above home,
    which is on the ground), else the default."""
    from urban.collision import AltitudeBand

    if args.alt_band is not None:
        return AltitudeBand(*args.alt_band)
    fence = mission.fence
    if fence is not None and fence.min_alt is not None:
        return AltitudeBand(float(fence.min_alt), float(fence.max_alt))
    return AltitudeBand()


def run_fly_sim(args: argparse.Namespace) -> int:
    from cargo_prm.cli_args import progress_of
    from cargo_prm.executive import OUTCOMES, REACHED, Executive
    from cargo_prm.missions import read_mission
    from cargo_prm.outputs import OutputFiles
    from urban.prm_rl import (
        MAX_EDGE,
        RolloutConditions,
        flight_simulator,
        load_agent,
        seed_keys,
        single_thread_torch,
    )
    from urban.world import UrbanWorld

    if args.csv is not None and args.csv.suffix.lower() != ".csv":
        raise InputError(f"telemetry output {args.csv} must end in .csv")
    if args.plot is not None and args.plot.suffix.lower() != ".png":
        raise InputError(f"plot output {args.plot} must end in .png")
    outputs = OutputFiles(csv=args.csv, plot=args.plot)
    mission = read_mission(args.mission)
    world = UrbanWorld.load(args.scene, _band(args, mission))
    route = mission_route(world, mission)
    single_thread_torch()
    agent = load_agent(args.policy, shield=not args.no_shield)
    conditions = RolloutConditions(wind_max=1.5 if args.wind is None else args.wind,
                                   noisy=not args.no_noise)
    length = float(np.linalg.norm(np.diff(route, axis=0), axis=1).sum())
    print(f"route     {len(route)} waypoints, {length:.0f} m in {world.scene.name}; "
          f"{args.runs} run(s), seed {args.seed}, agent {agent.name}", flush=True)
    legs = np.linalg.norm(np.diff(route, axis=0), axis=1)
    long = np.flatnonzero(legs > MAX_EDGE + 1e-6)
    if long.size:
        print(f"note      {long.size} leg(s) longer than the agent's validated {MAX_EDGE:g} m "
              f"(longest {legs.max():.1f} m, leg {int(np.argmax(legs)) + 1}): a PRM-SL "
              "route; PRM-RL routes (--local-planner rl) keep every leg within it", flush=True)
    sim = flight_simulator(world, args.runs, conditions, agent=agent)
    exe = Executive(switch_radius=sim.task.pass_radius, goal_radius=sim.task.goal_radius,
                    time_limit=args.time_limit, arrive_on_success=True)
    progress = progress_of(args)
    t0 = time.perf_counter()
    with outputs:
        steps = int(np.ceil(args.time_limit / sim.task.control_dt))
        with progress.task("flying", total=steps, unit="steps") as task:
            recorder = TelemetryRecorder(sim, task)
            result = exe.run(recorder, agent, [route] * args.runs, None,
                             keys=seed_keys(args.seed, args.runs),
                             finals=np.repeat(route[-1:], args.runs, axis=0))
        wall = time.perf_counter() - t0
        table = recorder.table()
        for i in range(args.runs):
            what = OUTCOMES[int(result.outcome[i])]
            if result.outcome[i] != REACHED and recorder.cause[i]:
                what += f" ({recorder.cause[i]})"
            print(f"run {i:<5} {what}: {result.time[i]:.1f} s, {result.legs_done[i]} of "
                  f"{len(route) - 1} legs, flown {result.path_length[i]:.0f} m, max swing "
                  f"{recorder.max_swing[i]:.2f} deg")
        reached = int(np.sum(result.outcome == REACHED))
        print(f"summary   {reached} of {args.runs} arrived at rest; simulated in {wall:.1f} s")
        if "csv" in outputs:
            write_telemetry(outputs.staged("csv"), table)
        if "plot" in outputs:
            plot_telemetry(outputs.staged("plot"), world, route, table,
                           float(np.rad2deg(sim.task.swing_bound)),
                           f"{mission.name}: {reached}/{args.runs} arrived, agent "
                           f"{agent.name}")
        outputs.commit()
    for name in ("csv", "plot"):
        if name in outputs:
            print(f"wrote     {outputs.targets[name]}")
    return 0 if reached == args.runs else 1
