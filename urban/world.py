"""An urban planning world: scene, vehicle, altitude band, checker and straight-line planner."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cargo_prm.errors import InputError
from cargo_prm.local_planner import StraightLine
from cargo_prm.resources import scenes_dir
from cargo_prm.space import Space
from urban.collision import AltitudeBand, UrbanChecker
from urban.scene import Scene, load_scene
from urban.vehicle import VehicleVolume

DEFAULT_SCENE = "urban/downtown.glb"


def default_scene_path() -> Path:
    return scenes_dir() / DEFAULT_SCENE


SHIPPED_SCENES = ("downtown", "helsinki", "training_block")


def resolve_scene(scene: str | Path | None) -> Path:
    """A scene file, or a shipped scene by name (``downtown``, ``helsinki``,
    ``training_block``); None for the default (downtown)."""
    if scene is None:
        return default_scene_path()
    path = Path(scene)
    if not path.exists() and str(scene) in SHIPPED_SCENES:
        return scenes_dir() / "urban" / f"{scene}.glb"
    return path


@dataclass(frozen=True)
class UrbanWorld:
    scene: Scene
    checker: UrbanChecker
    planner: StraightLine
    sidecar: dict

    @property
    def space(self) -> Space:
        return self.planner.space

    @classmethod
    def load(cls, scene_path: str | Path | None = None, band: AltitudeBand | None = None,
             vehicle: VehicleVolume | None = None) -> UrbanWorld:
        scene = load_scene(resolve_scene(scene_path))
        checker = UrbanChecker(scene, vehicle, band)
        return cls(scene, checker, StraightLine(checker.space(), checker), scene.meta)

    def default_endpoints(self) -> tuple[np.ndarray, np.ndarray]:
        try:
            return (np.asarray(self.sidecar["default_start"], float),
                    np.asarray(self.sidecar["default_goal"], float))
        except KeyError:
            raise InputError(f"scene {self.scene.source} names no default start and goal; give "
                             "--start and --goal") from None

    def geo_to_enu(self, lat_lon_alt: np.ndarray) -> np.ndarray:
        """WGS84 latitude, longitude (degrees) and altitude (metres AMSL) -> scene metres
        (through the scene's frame: a local ENU plane or its projected CRS)."""
        lat, lon, alt = lat_lon_alt
        if not (-90 <= lat <= 90 and -180 <= lon <= 180):
            raise InputError(f"latitude/longitude ({lat}, {lon}) out of range")
        return self.scene.geo_frame().from_geodetic(lat, lon, alt)[0]

    def meta(self) -> dict:
        v = self.checker.vehicle
        return {
            "robot": "urban",
            "scene": self.scene.source,
            "origin": list(self.scene.origin),
            "crs": self.scene.crs,
            "ground_z": self.scene.ground_z,
            "alt_band": [self.checker.band.min_height, self.checker.band.max_height],
            "vehicle": {"quad_radius": v.quad_radius, "cable_length": v.cable_length,
                        "cable_radius": v.cable_radius, "load_radius": v.load_radius,
                        "safety_margin": v.safety_margin},
            "frame": "scene ENU: x east, y north, z up, metres",
        }
