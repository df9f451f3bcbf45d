#!/usr/bin/env python3
"""Generate the shipped city scenes in scenes/urban/ from their recorded seeds.

    python tools/make_city.py [--out scenes/urban]

Writes binary glTF (Y-up, as glTF specifies) plus a JSON sidecar with the geodetic origin, the
up axis, the scale, the generator settings and default start/goal points:

* downtown.glb: about 1.6 km x 1.6 km, a 13 x 13 street grid, 500+ buildings and 8 towers,
  placed in Zurich (47.3769 N, 8.5417 E, 408 m);
* training_block.glb: one 50 m x 50 m block of four buildings (for controller training and
  small tests), at 47.3900 N, 8.5150 E.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cargo_prm.atomic import write_bytes_atomic, write_text_atomic  # noqa: E402
from urban.citygen import CitySpec, make_city, street_point  # noqa: E402

SCENES = {
    "downtown": {"seed": 7, "spec": CitySpec(), "origin": (47.3769, 8.5417, 408.0),
                 "start": (1, 2, 30.0), "goal": (11, 12, 30.0)},
    "training_block": {"seed": 3, "spec": CitySpec(size=72.0, block=50.0, street=22.0,
                                                  lots=(2, 2), towers=0, plaza_fraction=0.0,
                                                  height_range=(6.0, 30.0), setback=(3.0, 5.0)),
                       "origin": (47.3900, 8.5150, 410.0), "start": (0, 0, 15.0),
                       "goal": (1, 1, 15.0)},
}


def write_scene(out: Path, name: str, config: dict) -> dict:
    import trimesh

    vertices, faces, summary = make_city(config["seed"], config["spec"])
    gltf = np.column_stack([vertices[:, 0], vertices[:, 2], -vertices[:, 1]])  # ENU -> Y-up
    blob = trimesh.Trimesh(gltf, faces, process=False).export(file_type="glb")
    write_bytes_atomic(out / f"{name}.glb", blob)
    si, sj, sz = config["start"]
    gi, gj, gz = config["goal"]
    sidecar = {
        "name": name,
        "origin": dict(zip(("lat", "lon", "alt"), config["origin"], strict=True)),
        "up": "y",
        "scale": 1.0,
        "ground_z": 0.0,
        "extent": [[-summary["n_blocks"] * summary["street_pitch"] / 2] * 2,
                   [summary["n_blocks"] * summary["street_pitch"] / 2] * 2],
        "default_start": [*street_point(summary, si, sj), sz],
        "default_goal": [*street_point(summary, gi, gj), gz],
        "buildings": summary["buildings"],
        "generator": {"tool": "tools/make_city.py", "seed": config["seed"],
                      "spec": asdict(config["spec"])},
    }
    write_text_atomic(out / f"{name}.json", json.dumps(sidecar, indent=2) + "\n")
    return summary


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("scenes/urban"))
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    for name, config in SCENES.items():
        summary = write_scene(args.out, name, config)
        size = (args.out / f"{name}.glb").stat().st_size
        print(f"{name}.glb: {summary['buildings']} buildings, max height "
              f"{summary['max_height']:.0f} m, {size / 1024:.0f} KiB (seed {config['seed']})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
