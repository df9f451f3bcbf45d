"""OpenStreetMap import: tags to heights, footprints with courtyards, the shipped extract end to
end, and the README's real-city example."""

import hashlib
import json

import numpy as np
import pytest

from cargo_prm.resources import scenes_dir
from tests.cli_helpers import one_line, run
from urban.osm import OsmImportConfig, building_heights, parse_length

EXTRACT = scenes_dir() / "urban" / "osm" / "helsinki_centre.osm.pbf"
HELSINKI = scenes_dir() / "urban" / "helsinki.glb"


@pytest.mark.parametrize("text,metres", [
    ("12", 12.0), ("12.5 m", 12.5), ("7,5", 7.5), ("40 ft", 12.192), ("10'", 3.048),
    ("12'6\"", 3.81), ("tall", None), ("", None), (None, None),
])
def test_length_tags(text, metres):
    got = parse_length(text)
    assert got == pytest.approx(metres) if metres is not None else got is None


def test_height_rules():
    cfg = OsmImportConfig(level_height=3.0, default_height=10.0)
    assert building_heights({"height": "25"}, cfg) == (0.0, 25.0, "height")
    assert building_heights({"building:levels": "4", "roof:levels": "1"}, cfg) == \
        (0.0, 15.0, "levels")
    assert building_heights({}, cfg) == (0.0, 10.0, "default")
    assert building_heights({"height": "x", "building:levels": "2"}, cfg) == (0.0, 6.0, "levels")
    assert building_heights({"min_height": "8", "height": "14"}, cfg) == (8.0, 14.0, "height")
    assert building_heights({"building:min_level": "2", "building:levels": "5"}, cfg) == \
        (6.0, 15.0, "levels")
    # a spire part raised to 18 m with only roof:height: 18 + 5
    assert building_heights({"min_height": "18", "roof:height": "5"}, cfg) == \
        (18.0, 23.0, "default")


def _osm_xml(path):
    """A courtyard block (multipolygon with an inner ring, 4 levels), a touching 30 m tower
    sharing two of its nodes, and an 8-14 m bridge part: WGS84 near Helsinki."""
    lat0, lon0 = 60.17, 24.94
    dlat, dlon = 1 / 111_320, 1 / (111_320 * np.cos(np.radians(lat0)))  # ~1 m steps
    pts = {1: (0, 0), 2: (40, 0), 3: (40, 40), 4: (0, 40), 5: (10, 10), 6: (30, 10),
           7: (30, 30), 8: (10, 30), 9: (60, 0), 10: (60, 40), 11: (70, 0), 12: (90, 0),
           13: (90, 10), 14: (70, 10)}
    nodes = "".join(f'<node id="{i}" version="1" lat="{lat0 + y * dlat:.9f}" '
                    f'lon="{lon0 + x * dlon:.9f}"/>' for i, (x, y) in pts.items())

    def way(i, refs, tags=""):
        nds = "".join(f'<nd ref="{r}"/>' for r in refs)
        return f'<way id="{i}" version="1">{nds}{tags}</way>'

    ways = (way(100, [1, 2, 3, 4, 1]) + way(101, [5, 8, 7, 6, 5])
            + way(102, [2, 9, 10, 3, 2], '<tag k="building" v="yes"/><tag k="height" v="30"/>')
            + way(103, [11, 12, 13, 14, 11], '<tag k="building:part" v="bridge"/>'
                  '<tag k="min_height" v="8"/><tag k="height" v="14"/>'))
    rel = ('<relation id="200" version="1"><member type="way" ref="100" role="outer"/>'
           '<member type="way" ref="101" role="inner"/><tag k="type" v="multipolygon"/>'
           '<tag k="building" v="apartments"/><tag k="building:levels" v="4"/></relation>')
    path.write_text(f'<?xml version="1.0" encoding="UTF-8"?><osm version="0.6">{nodes}{ways}'
                    f"{rel}</osm>")
    return lat0, lon0, dlat, dlon


def test_footprints_with_courtyards_touching_buildings_and_raised_parts(tmp_path, capsys):
    from urban.collision import UrbanChecker
    from urban.scene import load_scene

    lat0, lon0, dlat, dlon = _osm_xml(tmp_path / "block.osm")
    code, out, err = run(capsys, "scene", "from-osm", str(tmp_path / "block.osm"), "--out",
                         str(tmp_path / "block.glb"), "--ground-alt", "5")
    assert code == 0, err
    assert "buildings 3 (1 building:part)" in out
    scene = load_scene(tmp_path / "block.glb")
    meta = scene.meta
    assert meta["crs"] == "EPSG:32635" and meta["up"] == "y" and "ODbL" in meta["license"]
    assert meta["provenance"]["height_sources"] == {"height": 2, "levels": 1, "default": 0}
    checker = UrbanChecker(scene)
    to_scene = scene.geo_frame().from_geodetic

    def at(x, y, z):  # metres east/north of node 1 -> scene metres
        return to_scene(lat0 + y * dlat, lon0 + x * dlon, 5.0 + z)[0]

    probes = {"in the block": (5, 5, 6), "in the courtyard": (20, 20, 6),
              "over the block": (5, 5, 12.5), "in the tower": (50, 20, 25),
              "under the bridge": (80, 5, 4), "in the bridge": (80, 5, 11),
              "over the bridge": (80, 5, 15)}
    inside = {k: bool(checker.inside(at(*v)[None])[0]) for k, v in probes.items()}
    assert inside == {"in the block": True, "in the courtyard": False,
                      "over the block": False, "in the tower": True,
                      "under the bridge": False, "in the bridge": True,
                      "over the bridge": False}
    assert scene.bounds[1, 2] == pytest.approx(30.0, abs=1e-4)


@pytest.mark.parametrize("args,message", [
    (["{extract}", "--out", "{tmp}/c.glb", "--ground-alt", "10", "--bbox", "10,10,11,11"],
     "no buildings touching the --bbox"),
    (["{extract}", "--out", "{tmp}/c.glb", "--ground-alt", "10", "--bbox", "61,24,60,25"],
     "S < N"),
    (["{tmp}/none.osm.pbf", "--out", "{tmp}/c.glb", "--ground-alt", "10"], "does not exist"),
    (["{tmp}/junk.osm", "--out", "{tmp}/c.glb", "--ground-alt", "10"], "not a readable"),
    (["{tmp}/c.txt", "--out", "{tmp}/c.glb", "--ground-alt", "10"], "not an OpenStreetMap"),
    (["{extract}", "--out", "{tmp}/c.obj", "--ground-alt", "10"], "must end in .glb"),
    (["{extract}", "--out", "{tmp}/no/c.glb", "--ground-alt", "10"], "does not exist"),
    (["{extract}", "--out", "{tmp}/c.glb"], "--ground-alt"),
    (["{extract}", "--out", "{tmp}/c.glb", "--ground-alt", "10", "--crs", "EPSG:4326"],
     "not a projected CRS"),
    # the --crs is checked before the extract is read (this one is unreadable)
    (["{tmp}/junk.osm", "--out", "{tmp}/c.glb", "--ground-alt", "10", "--crs", "EPSG:4326"],
     "not a projected CRS"),
    (["{tmp}/junk.osm", "--out", "{tmp}/c.glb", "--ground-alt", "10", "--crs", "EPSG:3857",
      "--bbox", "60.16,24.93,60.18,24.95"], "scale factor of 2.01"),
    (["{extract}", "--out", "{tmp}/c.glb", "--ground-alt", "10", "--crs", "EPSG:3857"],
     "scale factor of 2.01"),
    (["{extract}", "--out", "{tmp}/c.glb", "--ground-alt", "10", "--crs", "EPSG:32632"],
     "made for Between 6°E and 12°E"),
])
def test_bad_osm_input_is_one_line_and_writes_nothing(tmp_path, capsys, args, message):
    (tmp_path / "junk.osm").write_text("<osm><node id=")
    (tmp_path / "c.txt").write_text("x")
    before = sorted(p.name for p in tmp_path.iterdir())
    argv = [a.replace("{extract}", str(EXTRACT)).replace("{tmp}", str(tmp_path)) for a in args]
    code, _, err = run(capsys, "scene", "from-osm", *argv)
    assert code == 2
    assert message in one_line(err)
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_shipped_extract_imports_to_the_shipped_scene(tmp_path, capsys):
    from urban.scene import load_scene

    shipped_meta = json.loads(HELSINKI.with_suffix(".json").read_text())
    command = shipped_meta["provenance"]["command"].split()
    assert command[:4] == ["cargo-prm", "scene", "from-osm", EXTRACT.name]
    out = tmp_path / "helsinki.glb"
    argv = [str(EXTRACT) if a == EXTRACT.name else str(out) if a == "helsinki.glb" else a
            for a in command[3:]]
    code, text, err = run(capsys, "scene", "from-osm", *argv)
    assert code == 0, err
    fresh, shipped = load_scene(out), load_scene(HELSINKI)
    assert np.array_equal(fresh.faces, shipped.faces)
    assert np.allclose(fresh.vertices, shipped.vertices, atol=1e-4)
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta == shipped_meta
    assert meta["provenance"]["source_sha256"] == hashlib.sha256(EXTRACT.read_bytes()).hexdigest()
    assert "OpenStreetMap contributors" in meta["attribution"]
    assert meta["buildings"] > 500 and shipped.crs == "EPSG:32635"


def test_readme_real_city_example(tmp_path, capsys, monkeypatch):
    """The command the README shows for the Helsinki scene, as written there."""
    import re
    import shlex
    from pathlib import Path

    from cargo_prm.missions import read_mission

    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    block = re.search(r"```sh\n(cargo-prm urban plan --scene scenes/urban/helsinki\.glb[^`]*)```",
                      readme)
    assert block, "README lost its real-city example"
    argv = shlex.split(block.group(1).replace("\\\n", " "))[1:]
    monkeypatch.chdir(tmp_path)
    (tmp_path / "out").mkdir()
    (tmp_path / "scenes").symlink_to(scenes_dir())
    code, text, err = run(capsys, *argv)
    assert code == 0, err
    mission = read_mission(tmp_path / "out" / "helsinki.plan")
    meta = json.loads(HELSINKI.with_suffix(".json").read_text())
    s, w, n, e = meta["provenance"]["bbox_swne"]
    pos = mission.positions()
    assert np.all((pos[:, 0] > s) & (pos[:, 0] < n) & (pos[:, 1] > w) & (pos[:, 1] < e))
    assert mission.fence is not None and len(mission.fence.polygons[0]) == 4
    assert (tmp_path / "out" / "helsinki.png").read_bytes()[:4] == b"\x89PNG"
    assert re.search(r"path\s+\d+ waypoints", text)


def test_shipped_scenes_by_name():
    from urban.world import resolve_scene

    assert resolve_scene("helsinki") == HELSINKI
    assert resolve_scene(None).name == "downtown.glb"
    assert resolve_scene("no/such.glb").name == "such.glb"  # a path stays a path


@pytest.mark.parametrize("flag,value,message", [
    ("--default-start", "5,0,20", "--default-start 5,0,20 is inside a building"),
    ("--default-goal", "500,0,20", "--default-goal 500,0,20 lies outside the scene's extent"),
    ("--default-goal", "-30,15,0", "is not above the ground"),
])
def test_default_endpoints_are_checked_at_import(tmp_path, capsys, flag, value, message):
    # the block's centre is the scene origin: (5, 0) lies in the 30 m tower east of the block
    _osm_xml(tmp_path / "block.osm")
    code, _, err = run(capsys, "scene", "from-osm", str(tmp_path / "block.osm"), "--out",
                       str(tmp_path / "block.glb"), "--ground-alt", "5", f"{flag}={value}")
    assert code == 2
    assert message in one_line(err)
    assert not (tmp_path / "block.glb").exists()


def test_height_sources_add_up_to_the_buildings_kept():
    meta = json.loads(HELSINKI.with_suffix(".json").read_text())
    sources, skipped = meta["provenance"]["height_sources"], meta["provenance"]["skipped"]
    assert sum(sources.values()) == meta["buildings"]  # dropped slivers are counted apart
    assert skipped["too_small"] == 2


def test_from_osm_help_says_required_or_the_default_of_every_option(capsys):
    from cargo_prm.cli import main

    with pytest.raises(SystemExit):
        main(["scene", "from-osm", "--help"])
    text = capsys.readouterr().out
    for block in text.split("options:")[1].split("\n  -")[1:]:
        name = block.split()[0]
        if name in ("h,", "-quiet"):
            continue
        assert "default" in block, f"scene from-osm -{name} has no default in its help"
        if name in ("-out", "-ground-alt"):
            assert "required" in block, f"scene from-osm -{name} does not say it is required"
