#!/usr/bin/env python3
"""Regenerate the shipped indoor maps in scenes/indoor/ from their recorded seeds.

    python tools/make_indoor_maps.py [--out scenes/indoor]

Writes env1.txt, env2.txt, env3.txt (26 x 27 logical matrices, 1 = occupied, first row = top)
and office.png + office.yaml (ROS map_server format, 0.1 m per pixel).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cargo_prm.atomic import atomic_write, write_text_atomic  # noqa: E402
from indoor.generate import OFFICE_RES, office_map, small_map  # noqa: E402

SEEDS = {"env1": (1, 11), "env2": (2, 22), "env3": (3, 33)}  # name: (level, seed)
OFFICE_SEED = 2018


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("scenes/indoor"))
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    for name, (level, seed) in SEEDS.items():
        grid = small_map(level, seed)
        text = "\n".join(" ".join(str(int(v)) for v in row) for row in grid) + "\n"
        header = (f"# {name}: 26 x 27 logical matrix, 1 = occupied, first row = top; "
                  f"made by tools/make_indoor_maps.py (level {level}, seed {seed})\n")
        write_text_atomic(args.out / f"{name}.txt", header + text)
        print(f"{name}.txt: level {level}, seed {seed}, {grid.mean():.1%} occupied")
    from PIL import Image

    office = office_map(OFFICE_SEED)
    image = Image.fromarray(np.where(office, 0, 254).astype(np.uint8), mode="L")
    with atomic_write(args.out / "office.png", "wb") as handle:
        image.save(handle, format="PNG", optimize=True)
    write_text_atomic(
        args.out / "office.yaml",
        "# ROS map_server map; made by tools/make_indoor_maps.py "
        f"(office seed {OFFICE_SEED})\n"
        f"image: office.png\nresolution: {OFFICE_RES}\norigin: [0.0, 0.0, 0.0]\n"
        "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\nmode: trinary\n",
    )
    print(f"office.png: {office.shape[1]} x {office.shape[0]} cells at {OFFICE_RES} m, "
          f"seed {OFFICE_SEED}, {office.mean():.1%} occupied")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
