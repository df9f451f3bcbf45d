"""Fly mission files through ``cargo-prm fly`` on ``cargo-prm sitl`` and tally each flight.

Uses the command line as a user would: per mission, ``cargo-prm sitl`` is started on a free
loopback TCP port (home = the mission's home, ``--controller rl`` by default, a high
``--speedup``), ``cargo-prm fly --link tcp:... --mission FILE --json`` flies it, and the SITL is
stopped. Per mission it reports:

* completed: ``fly`` exited 0 (every item flown, landed or complete, see its summary);
* swing violations: the SITL's "Load swing ... over bound" STATUSTEXT events (it counts a
  crossing of the 10-degree bound at its 400 Hz physics), and telemetry samples over the bound
  in the ``fly`` CSV (5 Hz SWING) as a cross-check;
* collisions: the SITL's "Crash:" events (scene or ground);
* largest swing: the SITL's own figure (physics, printed at landing or crash), else the
  telemetry's;
* time: the flight on the vehicle's clock (take-off to landed), wall time, distance.

Exit 0 when every mission completed without a violation or collision, 1 otherwise, 2 on bad
input (a missing or unreadable mission, a bad argument).

Example (the 20-route SITL figure of issue 11, missions from ``cargo-prm urban plan`` or
``urban eval-prm --missions-dir``)::

    python tools/fly_sitl_missions.py missions/*.plan --controller rl --speedup 30 \\
        --json sitl_rl.json
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cargo_prm.errors import InputError  # noqa: E402

SWING_BOUND_DEG = 10.0
SERVING = "sitl      serving"
OVER_BOUND = re.compile(r"Load swing ([0-9.]+) deg over bound")
LARGEST = re.compile(r"largest load swing ([0-9.]+) deg, (\d+) over the")


def cli(*args: str) -> list[str]:
    """The ``cargo-prm`` command line of this checkout (its package first on the path)."""
    return [sys.executable, "-m", "cargo_prm.cli", *args]


def cli_env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [env.get("PYTHONPATH")])])
    env["PYTHONUNBUFFERED"] = "1"
    return env


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def start_sitl(home: tuple[float, float, float], args, log_path: Path,
               tries: int = 3) -> tuple[subprocess.Popen, int]:
    """``cargo-prm sitl`` on a free loopback port, once it says it is serving (a port taken
    between the probe and the bind is retried on another)."""
    last = ""
    for _ in range(tries):
        port = free_port()
        cmd = cli("sitl", "--listen", f"tcpin:127.0.0.1:{port}", "--speedup", f"{args.speedup:g}",
                  "--controller", args.controller,
                  "--home", f"{home[0]:.8f},{home[1]:.8f},{home[2]:.3f}")
        if args.scene is not None:
            cmd += ["--scene", str(args.scene)]
        if args.alt_band is not None:
            cmd += ["--alt-band", args.alt_band]
        with open(log_path, "w") as log:  # the child keeps its own copy of the descriptor
            proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=cli_env(),
                                    cwd=ROOT)
        deadline = time.monotonic() + args.start_timeout
        while time.monotonic() < deadline and proc.poll() is None:
            if SERVING in log_path.read_text(errors="replace"):
                return proc, port
            time.sleep(0.2)
        last = log_path.read_text(errors="replace").strip().splitlines()[-1:] or ["no output"]
        last = last[0]
        stop_sitl(proc)
        if proc.returncode not in (None, 0) and "cannot serve" not in last:
            break  # a refusal of its arguments (home, scene): another port will not help
    raise RuntimeError(f"cargo-prm sitl did not start: {last}")


def stop_sitl(proc: subprocess.Popen) -> None:
    """Ctrl-C, then a kill if it does not end within 10 s."""
    if proc.poll() is not None:
        return
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def parse_summary(stdout: str) -> dict | None:
    """The JSON summary ``cargo-prm fly --json`` printed (before its "wrote" line)."""
    start = stdout.find("{")
    if start < 0:
        return None
    try:
        summary, _ = json.JSONDecoder().raw_decode(stdout[start:])
    except json.JSONDecodeError:
        return None
    return summary if isinstance(summary, dict) else None


def telemetry_swing(csv_path: Path) -> tuple[float | None, int]:
    """Largest SWING in the ``fly`` telemetry CSV (degrees) and the samples over the bound."""
    if not csv_path.is_file():
        return None, 0
    values = []
    with open(csv_path, newline="") as f:
        for row in csv.DictReader(f):
            try:
                values.append(float(row["swing_deg"]))
            except (KeyError, TypeError, ValueError):
                continue
    values = [v for v in values if v == v]
    if not values:
        return None, 0
    return max(values), sum(v > SWING_BOUND_DEG for v in values)


def fly_one(mission_path: Path, home, args, work: Path) -> dict:
    """Fly one mission; its record (module docstring)."""
    work.mkdir(parents=True, exist_ok=True)
    sitl_log, csv_path = work / "sitl.log", work / "telemetry.csv"
    record: dict = {"mission": str(mission_path), "completed": False}
    t0 = time.monotonic()
    try:
        proc, port = start_sitl(home, args, sitl_log)
    except RuntimeError as exc:
        record["error"] = str(exc)
        return record
    try:
        cmd = cli("fly", "--link", f"tcp:127.0.0.1:{port}", "--mission", str(mission_path),
                  "--json", "--quiet", "--log", str(csv_path), "--plot",
                  str(work / "flight.png"), "--timeout", f"{args.timeout:g}")
        try:
            fly = subprocess.run(cmd, capture_output=True, text=True, env=cli_env(), cwd=ROOT,
                                 timeout=args.timeout + 300)
            rc, out, err = fly.returncode, fly.stdout, fly.stderr
        except subprocess.TimeoutExpired as exc:
            rc, out, err = None, exc.stdout or "", "cargo-prm fly did not return"
            out = out.decode() if isinstance(out, bytes) else out
        time.sleep(0.5)  # the SITL's landing lines
    finally:
        stop_sitl(proc)
    sitl_text = sitl_log.read_text(errors="replace")
    summary = parse_summary(out) or {}
    over = OVER_BOUND.findall(sitl_text)
    largest = LARGEST.findall(sitl_text)
    tel_max, tel_over = telemetry_swing(csv_path)
    physics_max = float(largest[-1][0]) if largest else None
    record.update({
        "completed": rc == 0 and bool(summary),
        "fly_exit": rc,
        "completion": summary.get("completion"),
        "items": summary.get("items"),
        "reached": summary.get("reached"),
        "swing_violations": len(over),
        "telemetry_samples_over_bound": tel_over,
        "collisions": len(re.findall(r"Crash: ", sitl_text)),
        "max_swing_deg": physics_max if physics_max is not None else
        (summary.get("max_swing_deg") if summary.get("max_swing_deg") is not None else tel_max),
        "max_swing_telemetry_deg": tel_max,
        "flight_vehicle_s": summary.get("flight_vehicle_s"),
        "flight_wall_s": summary.get("flight_wall_s"),
        "distance_m": summary.get("distance_m"),
        "failsafe": summary.get("failsafe"),
        "wall_s": time.monotonic() - t0,
    })
    if rc != 0:
        lines = [ln for ln in (err or "").strip().splitlines() if ln.strip()]
        record["error"] = lines[-1] if lines else f"cargo-prm fly exited {rc}"
    return record


def totals(records: list[dict]) -> dict:
    done = [r for r in records if r["completed"]]
    swings = [r["max_swing_deg"] for r in records if r.get("max_swing_deg") is not None]
    times = [r["flight_vehicle_s"] for r in done if r.get("flight_vehicle_s") is not None]
    dist = [r["distance_m"] for r in done if r.get("distance_m") is not None]
    return {
        "missions": len(records),
        "completed": len(done),
        "swing_violations": sum(r.get("swing_violations", 0) for r in records),
        "missions_with_violations": sum(bool(r.get("swing_violations")) for r in records),
        "collisions": sum(r.get("collisions", 0) for r in records),
        "largest_swing_deg": max(swings) if swings else None,
        "mean_flight_vehicle_s": sum(times) / len(times) if times else None,
        "mean_distance_m": sum(dist) / len(dist) if dist else None,
    }


def line(r: dict) -> str:
    """One mission's record in words."""
    if "swing_violations" not in r:  # the SITL did not start
        return f"FAILED ({r.get('error', 'no summary')})"
    swing = "-" if r.get("max_swing_deg") is None else f"{r['max_swing_deg']:.2f} deg"
    t = "-" if r.get("flight_vehicle_s") is None else f"{r['flight_vehicle_s']:.0f} s"
    d = "-" if r.get("distance_m") is None else f"{r['distance_m']:.0f} m"
    head = "completed" if r["completed"] else f"NOT completed ({r.get('error', '')})"
    return (f"{head}: {t} on the vehicle's clock, {d}, largest swing {swing}, "
            f"{r['swing_violations']} swing violation(s), {r['collisions']} collision(s)")


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("missions", nargs="+", type=Path, help="mission files (.plan, .waypoints, "
                   ".kml, .geojson)")
    p.add_argument("--controller", choices=("rl", "pd"), default="rl",
                   help="the SITL's AUTO guidance (default rl)")
    p.add_argument("--scene", type=Path, help="scene the missions were planned in (default: "
                   "the shipped downtown)")
    p.add_argument("--alt-band", help="MIN,MAX: with --controller rl, the band the missions "
                   "were planned in (default the SITL's, 10,120)")
    p.add_argument("--speedup", type=float, default=30.0,
                   help="SITL simulated seconds per wall second (default 30; a slower machine "
                   "just runs behind, every wait is on the vehicle's clock)")
    p.add_argument("--timeout", type=float, default=1800.0,
                   help="wall seconds per flight before fly gives up (default 1800)")
    p.add_argument("--start-timeout", type=float, default=120.0,
                   help="wall seconds for the SITL to start serving (default 120)")
    p.add_argument("--json", type=Path, help="write the per-mission records and totals here")
    p.add_argument("--keep", type=Path, help="keep each flight's sitl.log, telemetry.csv and "
                   "flight.png in this folder (one subfolder per mission)")
    args = p.parse_args(argv)
    if not args.speedup > 0 or not args.timeout > 0 or not args.start_timeout > 0:
        raise InputError("--speedup, --timeout and --start-timeout must be positive")
    if args.alt_band is not None and args.controller != "rl":
        raise InputError("--alt-band is the rl guidance's band; give it with --controller rl")
    return args


def main(argv=None) -> int:
    from cargo_prm.missions import read_mission
    from cargo_prm.outputs import check_writable

    args = parse_args(argv)
    if args.json is not None:
        check_writable(args.json, "--json")
    homes = []
    for path in args.missions:  # every mission read before any flight
        m = read_mission(path)
        homes.append((m.home.lat, m.home.lon, m.home.alt_amsl))
    records = []
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="fly_sitl_") as tmp:
        base = Path(tmp) if args.keep is None else args.keep
        for i, (path, home) in enumerate(zip(args.missions, homes, strict=True)):
            record = fly_one(path.resolve(), home, args, base / f"{i:03d}_{path.stem}")
            records.append(record)
            elapsed = time.monotonic() - t0
            eta = elapsed / (i + 1) * (len(args.missions) - i - 1)
            print(f"[{i + 1}/{len(args.missions)}] {path.name}: {line(record)} "
                  f"(wall {record['wall_s']:.0f} s; ETA {eta:.0f} s)", flush=True)
    total = totals(records)
    big = total["largest_swing_deg"]
    print(f"total     {total['completed']} of {total['missions']} completed, "
          f"{total['swing_violations']} swing violation(s) in "
          f"{total['missions_with_violations']} mission(s), {total['collisions']} "
          f"collision(s), largest swing {'-' if big is None else f'{big:.2f} deg'}", flush=True)
    if args.json is not None:
        from cargo_prm.atomic import write_text_atomic

        out = {"command": " ".join([Path(sys.argv[0]).name, *sys.argv[1:]]),
               "controller": args.controller, "speedup": args.speedup,
               "scene": None if args.scene is None else str(args.scene),
               "alt_band": args.alt_band, "totals": total, "missions": records}
        write_text_atomic(args.json, json.dumps(out, indent=2) + "\n")
        print(f"wrote     {args.json}")
    ok = total["completed"] == total["missions"] and not total["swing_violations"] \
        and not total["collisions"]
    return 0 if ok else 1


if __name__ == "__main__":
    try:
        sys.exit(main())
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt:
        sys.exit(130)
