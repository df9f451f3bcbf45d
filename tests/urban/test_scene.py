"""Scene loading: every mesh format, sidecars, merging, and malformed meshes."""

import json

import numpy as np
import pytest
import trimesh

from cargo_prm import InputError
from urban.scene import load_scene


def _box():
    m = trimesh.creation.box(extents=(10.0, 20.0, 30.0))
    m.apply_translation((5.0, 10.0, 15.0))  # x 0..10, y 0..20, z 0..30
    return m


@pytest.mark.parametrize("suffix", [".obj", ".stl", ".ply", ".off", ".glb"])
def test_every_format_loads_to_the_same_enu_box(tmp_path, suffix):
    mesh = _box()
    path = tmp_path / f"box{suffix}"
    if suffix == ".glb":  # glTF is Y-up: store (x, z, -y), the loader maps it back
        gl = mesh.copy()
        gl.vertices = np.column_stack([mesh.vertices[:, 0], mesh.vertices[:, 2],
                                       -mesh.vertices[:, 1]])
        gl.export(path)
    else:
        mesh.export(path)
    (tmp_path / "box.json").write_text(json.dumps({"up": "y" if suffix == ".glb" else "z"}))
    scene = load_scene(path)
    assert np.allclose(scene.bounds, [[0, 0, 0], [10, 20, 30]], atol=1e-5)
    assert scene.ground_z == pytest.approx(0.0)
    assert scene.watertight


def test_sidecar_json_and_toml_set_origin_up_scale(tmp_path):
    mesh = _box()
    yup = mesh.copy()
    yup.vertices = np.column_stack([mesh.vertices[:, 0], mesh.vertices[:, 2],
                                    -mesh.vertices[:, 1]]) * 100.0  # centimetres, Y-up
    yup.export(tmp_path / "a.obj")
    (tmp_path / "a.json").write_text(json.dumps(
        {"origin": {"lat": 47.5, "lon": 8.25, "alt": 410.0}, "up": "y", "scale": 0.01}))
    scene = load_scene(tmp_path / "a.obj")
    assert scene.origin == (47.5, 8.25, 410.0)
    assert np.allclose(scene.bounds, [[0, 0, 0], [10, 20, 30]], atol=1e-5)
    yup.export(tmp_path / "b.stl")
    (tmp_path / "b.toml").write_text('up = "y"\nscale = 0.01\nground_z = 2.0\n'
                                     '[origin]\nlat = 1.0\nlon = 2.0\nalt = 3.0\n')
    scene = load_scene(tmp_path / "b.stl")
    assert scene.origin == (1.0, 2.0, 3.0) and scene.ground_z == 2.0


def test_several_meshes_merge_into_one_model(tmp_path):
    _box().export(tmp_path / "main.obj")
    other = _box()
    other.apply_translation((50.0, 0.0, 0.0))
    other.export(tmp_path / "annex.stl")
    (tmp_path / "main.json").write_text(json.dumps({"up": "z", "meshes": ["annex.stl"]}))
    scene = load_scene(tmp_path / "main.obj")
    assert len(scene.faces) == 24 and len(scene.buildings()) == 2
    assert scene.bounds[1, 0] == pytest.approx(60.0)


def test_bad_meshes_are_one_line_errors(tmp_path):
    (tmp_path / "text.obj").write_text("this is not a mesh\n")
    (tmp_path / "empty.ply").write_bytes(b"")
    (tmp_path / "flat.obj").write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n")
    (tmp_path / "nan.obj").write_text("v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n")
    for name in ("text", "empty", "flat", "nan"):
        (tmp_path / f"{name}.json").write_text('{"up": "z"}')
    (tmp_path / "mesh.xyz").write_text("1 2 3\n")
    (tmp_path / "bad_side.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    (tmp_path / "bad_side.json").write_text("{not json")
    cases = {"text.obj": "empty|readable", "empty.ply": "empty|readable",
             "flat.obj": "degenerate", "nan.obj": "non-finite|readable",
             "mesh.xyz": "unknown extension", "bad_side.obj": "not valid JSON",
             "missing.glb": "does not exist"}
    for name, message in cases.items():
        with pytest.raises(InputError, match=message) as info:
            load_scene(tmp_path / name)
        assert "\n" not in str(info.value)
