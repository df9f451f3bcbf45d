"""Make N delivery missions of at least ``--min-distance`` metres across a scene with
``cargo-prm urban plan`` (for ``tools/fly_sitl_missions.py``).

Start and goal pairs are drawn from one seed: uniform over the scene's planning space, at a
height drawn in ``--height`` above the ground, at least ``--min-distance`` apart (straight
line), both free with their take-off and landing columns (the checks ``urban plan`` itself
makes, :func:`urban.flight_checks.check_flown_ends`); pairs that fail are drawn again. Each
pair is planned by the command line as a user would (one roadmap file, built by the first
query and reused by the others), written as ``DIR/mission_NNN.plan``. A query without a path
(exit 1) is replaced by a fresh pair; a list of the pairs goes to ``DIR/pairs.json``.

Example (20 PRM-SL missions over downtown, seed 0)::

    python tools/make_sitl_missions.py out/sitl_missions --count 20 --seed 0
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cargo_prm.errors import InputError  # noqa: E402


def draw_pair(world, rng: np.random.Generator, min_distance: float,
              height: tuple[float, float], tries: int = 2000) -> tuple[np.ndarray, np.ndarray]:
    """A free start and goal (scene ENU m) at least ``min_distance`` apart."""
    from urban.flight_checks import check_flown_ends

    low, high = world.space.low, world.space.high
    g = world.scene.ground_z
    for _ in range(tries):
        ends = []
        for _ in range(2):
            xy = rng.uniform(low[:2], high[:2])
            ends.append(np.array([xy[0], xy[1], g + rng.uniform(*height)]))
        s, e = ends
        if np.linalg.norm(e[:2] - s[:2]) < min_distance:
            continue
        if not world.checker.points_free(np.stack([s, e])).all():
            continue
        try:
            check_flown_ends(world.checker, s, e, "ground")
        except InputError:
            continue
        return s, e
    raise InputError(f"no free start and goal {min_distance:g} m apart found in {tries} draws; "
                     "lower --min-distance")


def main(argv=None) -> int:
    from cargo_prm.atomic import write_text_atomic
    from urban.collision import AltitudeBand
    from urban.world import UrbanWorld

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("out", type=Path, help="folder for the missions (created)")
    p.add_argument("--count", type=int, default=20, help="missions (default 20)")
    p.add_argument("--seed", type=int, default=0, help="seed of the start/goal draws")
    p.add_argument("--scene", default=None, help="scene (default downtown)")
    p.add_argument("--alt-band", default="10,120", help="MIN,MAX m (default 10,120)")
    p.add_argument("--height", default="30,60", help="MIN,MAX height of start and goal above "
                   "the ground, m (default 30,60)")
    p.add_argument("--min-distance", type=float, default=1000.0,
                   help="least straight-line distance start to goal, m (default 1000)")
    p.add_argument("--hold", type=float, default=5.0, help="hold at the delivery point, s")
    p.add_argument("--plan-args", default="", help="more arguments for cargo-prm urban plan "
                   "(e.g. '--local-planner rl --rollouts 10')")
    args = p.parse_args(argv)
    if args.count < 1:
        raise InputError("--count must be at least 1")
    band = tuple(float(v) for v in args.alt_band.split(","))
    height = tuple(float(v) for v in args.height.split(","))
    world = UrbanWorld.load(args.scene, AltitudeBand(*band))
    args.out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng([args.seed, 0x5117])
    pairs = []
    roadmap = args.out / "roadmap.npz"
    while len(pairs) < args.count:
        s, e = draw_pair(world, rng, args.min_distance, height)
        target = args.out / f"mission_{len(pairs):03d}.plan"
        cmd = [sys.executable, "-m", "cargo_prm.cli", "urban", "plan", "--quiet",
               f"--start={s[0]:.2f},{s[1]:.2f},{s[2]:.2f}",
               f"--goal={e[0]:.2f},{e[1]:.2f},{e[2]:.2f}", "--alt-band", args.alt_band,
               "--hold", f"{args.hold:g}", "--roadmap", str(roadmap), "--out", str(target),
               *([] if args.scene is None else ["--scene", args.scene]),
               *args.plan_args.split()]
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(
            [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]))
        done = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, env=env)
        if done.returncode == 1:  # no path: another pair
            print(f"no path   {s.round(1).tolist()} -> {e.round(1).tolist()}", flush=True)
            continue
        if done.returncode != 0:
            raise InputError(f"cargo-prm urban plan failed: "
                             f"{(done.stderr.strip().splitlines() or ['?'])[-1]}")
        length = next((ln for ln in done.stdout.splitlines() if ln.startswith("path")), "")
        pairs.append({"mission": target.name, "start": s.tolist(), "goal": e.tolist(),
                      "straight_m": float(np.linalg.norm(e - s)), "plan": length.strip()})
        print(f"[{len(pairs)}/{args.count}] {target}: {length.strip()}", flush=True)
    write_text_atomic(args.out / "pairs.json", json.dumps(
        {"seed": args.seed, "command": " ".join(sys.argv), "pairs": pairs}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
