"""Cut the buildings out of an OpenStreetMap extract: every way and relation tagged ``building``
or ``building:part`` (optionally only those with a node in a bounding box), with the nodes and
member ways they reference, unchanged (ids, versions and tags kept; referenced nodes lose their
own tags). Used to make the shipped ``scenes/urban/osm/`` extract from a larger one.

    python tools/crop_osm.py SOURCE.osm.pbf OUT.osm.pbf [--bbox S,W,N,E]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    import osmium

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("source", type=Path)
    parser.add_argument("out", type=Path)
    parser.add_argument("--bbox", help="S,W,N,E in degrees")
    args = parser.parse_args(argv)
    box = None
    if args.bbox:
        s, w, n, e = (float(v) for v in args.bbox.split(","))
        box = (s, w, n, e)
    keys = ("building", "building:part")
    kept = 0
    processor = osmium.FileProcessor(str(args.source)).with_locations()
    with osmium.BackReferenceWriter(str(args.out), ref_src=str(args.source), overwrite=True,
                                    relation_depth=0) as writer:
        for obj in processor:
            if obj.is_node() or not any(k in obj.tags and obj.tags[k] != "no" for k in keys):
                continue
            if obj.is_way() and box is not None:
                if not any(n.location.valid() and box[0] <= n.lat <= box[2]
                           and box[1] <= n.lon <= box[3] for n in obj.nodes):
                    continue
            writer.add(obj)
            kept += 1
    print(f"wrote {args.out}: {kept} building ways and relations", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
