#!/usr/bin/env python3
"""Benchmark: cargo_prm against OMPL's C++ PRM with compiled validity checking, same samples.

    python tools/bench_compiled.py [--seeds 9] [--urban-seeds 5] [--skip-urban] [--quick]
        [--skip-python-ompl] [--json results.json]

The C++ side is tools/ompl_harness.cpp, compiled here against Debian's libompl-dev and
libfcl-dev (installed with apt-get when missing and running as root; never a runtime dependency
of cargo_prm). Per seed, cargo_prm's sampler draws the free nodes once and every planner gets
those same nodes in the same order (OMPL through ``PRM::addMilestone``), the same connection
rule (every pair within the connection distance; OMPL's PRM with a radius connection strategy)
and the same start and goal, attached by the same rule. Rows:

* ``cargo_prm``: ``Roadmap.from_nodes`` + ``query`` (numba grid kernel indoors; urban: FCL with
  the Open3D clearance pre-filter, and a second row with FCL alone).
* ``OMPL C++, exact``: indoors the same exact cell traversal compiled in C++ as OMPL's motion
  validator (the same motion resolution: exact); urban: FCL on a BVH of the same mesh sweeping
  the same vehicle shapes (quadrotor capsule, load capsule, cable prism) as cargo_prm's exact path.
* ``OMPL C++, discrete``: indoors OMPL's stock DiscreteMotionValidator over a compiled grid
  look-up, states every half cell (not exact: it can step over a cell corner).
* ``OMPL Python bindings``: tools/bench_prm.py's run (OMPL's own sampling, k = 10, a Python
  validity callback): the earlier comparison, kept as a second reference.

Runs are interleaved per seed (the order rotates every seed), the garbage collector is paused
during cargo_prm's timed runs, and each row reports min / median / max over the seeds of the
build + query time and of the motion checks per second during the build (OMPL: checkMotion calls
over the time spent in them; cargo_prm: candidate edges over its validation stage). Sampling and
loading the map or mesh are outside every timing. Seeds here are report seeds (0..N-1); nothing
was tuned on them.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cargo_prm import NoPathError, Roadmap, query  # noqa: E402
from cargo_prm.resources import scenes_dir  # noqa: E402
from cargo_prm.roadmap import sample_free  # noqa: E402

HARNESS_SRC = ROOT / "tools" / "ompl_harness.cpp"
HARNESS_BIN = ROOT / "build" / "ompl_harness"
DEBIAN_PACKAGES = ("libompl-dev", "libfcl-dev", "g++")


def ompl_include() -> Path | None:
    """Debian's OMPL header folder (/usr/include/ompl-1.5 on bookworm), if installed."""
    found = sorted(Path("/usr/include").glob("ompl-*"))
    return found[-1] if found else None


def compile_command(include: Path) -> list[str]:
    return ["g++", "-O2", "-std=c++17", str(HARNESS_SRC), f"-I{include}",
            "-I/usr/include/eigen3", "-lompl", "-lfcl", "-lccd", "-o", str(HARNESS_BIN)]


@dataclass(frozen=True)
class IndoorCase:
    name: str
    map_file: str
    nodes: int
    radius: float
    start: tuple[float, float]
    goal: tuple[float, float]
    robot_radius: float = 0.2


INDOOR = (
    IndoorCase("env2 26 x 27, 350 nodes", "indoor/env2.txt", 350, 3.0, (3.0, 3.0), (23.0, 23.0)),
    IndoorCase("office 100 m x 60 m, 10,000 nodes", "indoor/office.yaml", 10_000, 1.5,
               (2.0, 18.5), (97.5, 41.5)),
)


def ensure_harness() -> Path:
    """Compile tools/ompl_harness.cpp (installing the Debian packages as root when missing)."""
    if HARNESS_BIN.exists() and HARNESS_BIN.stat().st_mtime >= HARNESS_SRC.stat().st_mtime:
        return HARNESS_BIN
    if ompl_include() is None or not Path("/usr/include/fcl").is_dir():
        if os.geteuid() != 0 or shutil.which("apt-get") is None:
            raise SystemExit("the C++ comparison needs Debian's " + " ".join(DEBIAN_PACKAGES)
                             + ": apt-get install -y " + " ".join(DEBIAN_PACKAGES))
        print("installing " + " ".join(DEBIAN_PACKAGES) + " (apt-get) ...", flush=True)
        env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
        subprocess.run(["apt-get", "update", "-qq"], check=True, env=env)
        subprocess.run(["apt-get", "install", "-y", "-qq", *DEBIAN_PACKAGES], check=True, env=env)
    HARNESS_BIN.parent.mkdir(exist_ok=True)
    print("compiling tools/ompl_harness.cpp ...", flush=True)
    subprocess.run(compile_command(ompl_include()), check=True)
    return HARNESS_BIN


def write_params(folder: Path, **params) -> None:
    lines = []
    for key, value in params.items():
        values = np.atleast_1d(np.asarray(value, dtype=float))
        lines.append(key + " " + " ".join(repr(float(v)) for v in values))
    (folder / "params.txt").write_text("\n".join(lines) + "\n")


def run_harness(mode: str, folder: Path) -> dict:
    out = subprocess.run([str(HARNESS_BIN), mode, str(folder)], capture_output=True, text=True,
                         check=True, timeout=3600)
    return json.loads(out.stdout.strip().splitlines()[-1])


def timed_cargo(space, planner, nodes, radius, start, goal) -> dict:
    gc.disable()
    try:
        t0 = time.perf_counter()
        roadmap = Roadmap.from_nodes(space, planner, nodes, connection_distance=radius)
        t1 = time.perf_counter()
        try:
            length = query(roadmap, planner, start, goal).length
        except NoPathError:
            length = float("nan")
        t2 = time.perf_counter()
    finally:
        gc.enable()
    st = roadmap.stats
    return {"build_s": t1 - t0, "query_s": t2 - t1, "checks": st["candidates"],
            "check_s": st["validate_s"], "edges": roadmap.n_edges, "length": length}


def spread(values: list[float]) -> tuple[float, float, float]:
    return min(values), statistics.median(values), max(values)


def report(name: str, rows: dict[str, list[dict]], reference: str) -> dict:
    """Print min/median/max per row and the ratios against ``reference``; returns the figures."""
    print(f"== {name}")
    figures = {}
    ref_total = [r["build_s"] + r["query_s"] for r in rows[reference]]
    ref_rate = [r["checks"] / r["check_s"] for r in rows[reference] if r["check_s"] > 0]
    for label, runs in rows.items():
        total = [r["build_s"] + r["query_s"] for r in runs]
        rate = [r["checks"] / r["check_s"] for r in runs if r["check_s"] > 0]
        lengths = [r["length"] for r in runs]
        lo, med, hi = spread(total)
        line = (f"  {label:<34} build+query {lo * 1e3:9.1f} / {med * 1e3:9.1f} / "
                f"{hi * 1e3:9.1f} ms")
        fig = {"total_s": [lo, med, hi], "edges": [r["edges"] for r in runs],
               "checks": [r["checks"] for r in runs], "length": lengths}
        if rate:
            rlo, rmed, rhi = spread(rate)
            line += f"; motion checks {rlo:12,.0f} / {rmed:12,.0f} / {rhi:12,.0f} /s"
            fig["checks_per_s"] = [rlo, rmed, rhi]
        print(line)
        if label != reference:
            ratio = [t / ref for t, ref in zip(total, ref_total, strict=False)]
            same_len = [a / b for a, b in zip(lengths, [r["length"] for r in rows[reference]],
                                              strict=False) if np.isfinite(a) and np.isfinite(b)]
            msg = (f"      time vs {reference}: {min(ratio):.2f} / {statistics.median(ratio):.2f}"
                   f" / {max(ratio):.2f}x")
            if rate and ref_rate:
                # time per check of the reference over this row's (> 1: the reference is slower)
                per = [a / b for a, b in zip(rate, ref_rate, strict=False)]
                msg += (f"; {reference}'s time per motion check / this row's: "
                        f"{min(per):.2f} / {statistics.median(per):.2f} / {max(per):.2f}x")
                fig["per_check_ratio_cargo_over_row"] = [min(per), statistics.median(per),
                                                         max(per)]
            if same_len:
                msg += f"; path length ratio (this / {reference}) {np.mean(same_len):.4f}"
            print(msg)
            fig["time_ratio_vs_cargo"] = [min(ratio), statistics.median(ratio), max(ratio)]
        figures[label] = fig
    return figures


def indoor_case(case: IndoorCase, seeds: int, python_ompl: bool) -> dict:
    from indoor.world import IndoorWorld

    world = IndoorWorld.load(scenes_dir() / case.map_file, case.robot_radius)
    grid, checker = world.inflated, world.checker
    start, goal = np.array(case.start), np.array(case.goal)
    labels = ["cargo_prm", "OMPL C++, exact traversal", "OMPL C++, discrete half-cell"]
    if python_ompl:
        labels.append("OMPL Python bindings (k=10)")
    rows: dict[str, list[dict]] = {label: [] for label in labels}
    step = 0.5 * grid.resolution / float(np.linalg.norm(world.space.high - world.space.low))
    with tempfile.TemporaryDirectory(prefix="bench_compiled_") as tmp:
        folder = Path(tmp)
        np.ascontiguousarray(grid.occupied, dtype=np.uint8).tofile(folder / "occ.u8")
        np.ascontiguousarray(checker._clearance, dtype=np.float64).tofile(folder / "clearance.f64")
        timed_cargo(world.space, world.planner, sample_free(world.space, world.planner, 50,
                    np.random.default_rng(99)), case.radius, start, goal)  # warm up numba
        for seed in range(seeds):
            nodes = sample_free(world.space, world.planner, case.nodes,
                                np.random.default_rng(seed))
            nodes.astype(np.float64).tofile(folder / "nodes.f64")
            write_params(folder, dim=2, n=len(nodes), low=world.space.low, high=world.space.high,
                         radius=case.radius, start=start, goal=goal, rows=grid.rows,
                         cols=grid.cols, origin=grid.origin, resolution=grid.resolution,
                         step=step)
            jobs = {
                labels[0]: lambda n=nodes: timed_cargo(world.space, world.planner, n,
                                                       case.radius, start, goal),
                labels[1]: lambda: run_harness("indoor-exact", folder),
                labels[2]: lambda: run_harness("indoor-discrete", folder),
            }
            if python_ompl:
                jobs[labels[3]] = lambda s=seed: python_bindings_row(world, case, s)
            order = labels[seed % len(labels):] + labels[:seed % len(labels)]
            for label in order:  # interleaved, the order rotating with the seed
                rows[label].append(jobs[label]())
    exact, ours = rows[labels[1]], rows[labels[0]]
    same = all(a["edges"] == b["edges"] for a, b in zip(exact, ours, strict=True))
    figures = report(f"{case.name}, connection distance {case.radius:g} m, {seeds} seeds "
                     "(min / median / max)", rows, "cargo_prm")
    print(f"      same roadmap edges as OMPL C++ exact on every seed: {same}")
    figures["same_edges_as_exact"] = same
    return figures


def python_bindings_row(world, case: IndoorCase, seed: int) -> dict:
    sys.path.insert(0, str(ROOT / "tools"))
    from bench_prm import Case, run_ompl

    legacy = Case(case.name, case.map_file, case.nodes, 10, case.radius, case.robot_radius,
                  case.start, case.goal)
    elapsed, length, milestones = run_ompl(world, legacy, seed)
    return {"build_s": elapsed, "query_s": 0.0, "checks": 0, "check_s": 0.0,
            "edges": -1, "length": length}


def urban_case(nodes_n: int, radius: float, seeds: int) -> dict:
    from urban.collision import UrbanChecker
    from urban.world import UrbanWorld

    world = UrbanWorld.load()
    scene, checker = world.scene, world.checker
    exact = UrbanChecker(scene, checker.vehicle, checker.band, fast_path=False)
    from cargo_prm.local_planner import StraightLine

    exact_planner = StraightLine(world.space, exact)
    start, goal = world.default_endpoints()
    v = checker.vehicle
    labels = ["cargo_prm", "cargo_prm, FCL only (no pre-filter)", "OMPL C++ + FCL"]
    rows: dict[str, list[dict]] = {label: [] for label in labels}
    with tempfile.TemporaryDirectory(prefix="bench_compiled_") as tmp:
        folder = Path(tmp)
        scene.vertices.astype(np.float64).tofile(folder / "vertices.f64")
        scene.faces.astype(np.int32).tofile(folder / "faces.i32")
        for seed in range(seeds):
            nodes = sample_free(world.space, world.planner, nodes_n, np.random.default_rng(seed))
            nodes.astype(np.float64).tofile(folder / "nodes.f64")
            write_params(folder, dim=3, n=len(nodes), low=world.space.low, high=world.space.high,
                         radius=radius, start=start, goal=goal, nv=len(scene.vertices),
                         nf=len(scene.faces), r_quad=v.r_quad, r_load=v.r_load,
                         r_cable=v.r_cable, cable_length=v.cable_length)
            jobs = {
                labels[0]: lambda n=nodes: timed_cargo(world.space, world.planner, n, radius,
                                                       start, goal),
                labels[1]: lambda n=nodes: timed_cargo(world.space, exact_planner, n, radius,
                                                       start, goal),
                labels[2]: lambda: run_harness("urban", folder),
            }
            order = labels[seed % len(labels):] + labels[:seed % len(labels)]
            for label in order:
                rows[label].append(jobs[label]())
    same = all(a["edges"] == b["edges"] for a, b in zip(rows[labels[1]], rows[labels[2]],
                                                          strict=True))
    figures = report(f"urban downtown, {nodes_n:,} nodes, connection distance {radius:g} m, "
                     f"{seeds} seeds (min / median / max)", rows, "cargo_prm")
    print(f"      same roadmap edges, cargo_prm FCL only vs OMPL C++ + FCL: {same} "
          f"({[r['edges'] for r in rows[labels[1]]]} vs {[r['edges'] for r in rows[labels[2]]]})")
    figures["same_edges_fcl"] = same
    fcl, ompl = rows[labels[1]], rows[labels[2]]
    per_check = [(f["check_s"] / f["checks"]) / (o["check_s"] / o["checks"])
                 for f, o in zip(fcl, ompl, strict=True) if f["checks"] and o["checks"]]
    total = [(f["build_s"] + f["query_s"]) / (o["build_s"] + o["query_s"])
             for f, o in zip(fcl, ompl, strict=True)]
    print("      cargo_prm FCL only / OMPL C++ + FCL, per seed (min / median / max; > 1: "
          "cargo_prm slower): time per motion check "
          + " / ".join(f"{v:.2f}" for v in spread(per_check)) + "x, build+query "
          + " / ".join(f"{v:.2f}" for v in spread(total)) + "x")
    figures["fcl_only_over_ompl"] = {"time_per_check": list(spread(per_check)),
                                     "build_query": list(spread(total))}
    return figures


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=9, help="indoor seeds per case (default 9)")
    parser.add_argument("--urban-seeds", type=int, default=5, help="urban seeds (default 5)")
    parser.add_argument("--urban-nodes", type=int, default=5000, help="default 5000")
    parser.add_argument("--quick", action="store_true", help="only env2 and 1,000 urban nodes")
    parser.add_argument("--skip-urban", action="store_true")
    parser.add_argument("--skip-python-ompl", action="store_true",
                        help="leave out the OMPL Python-bindings row")
    parser.add_argument("--json", type=Path, help="also write the figures as JSON")
    args = parser.parse_args(argv)
    if args.json is not None and not args.json.parent.is_dir():
        parser.error(f"folder {args.json.parent} does not exist")
    ensure_harness()
    python_ompl = not args.skip_python_ompl
    if python_ompl:
        try:
            from ompl import util as ou
        except ImportError:
            print("OMPL's Python bindings are missing (pip install ompl): that row is left out")
            python_ompl = False
        else:
            ou.setLogLevel(ou.LogLevel.LOG_WARN)
            ou.RNG.setSeed(1)
    results = {}
    for case in INDOOR[:1] if args.quick else INDOOR:
        results[case.name] = indoor_case(case, args.seeds, python_ompl)
    if not args.skip_urban:
        n = 1000 if args.quick else args.urban_nodes
        results["urban"] = urban_case(n, 100.0, args.urban_seeds)
    if args.json is not None:
        args.json.write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
