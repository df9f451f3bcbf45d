"""``--roadmap FILE``: reuse a saved roadmap only when it is what the user asked for.

A command given ``--roadmap FILE`` loads the file when it exists and builds (then saves) it
otherwise. When the file exists but holds another roadmap than the options given explicitly
(``--nodes``, ``--connection-distance``, ``--k``, ``--seed``) or was built for another map, the
command refuses with what differs, unless ``--rebuild`` asks to build it anew and overwrite it.
Options left out take the file's values.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path

from cargo_prm.errors import RoadmapFileError
from cargo_prm.local_planner import LocalPlanner
from cargo_prm.roadmap import Roadmap


def _describe(key: str, value) -> str:
    if key == "nodes":
        return f"{value} nodes"
    if key == "connection_distance":
        return "no connection distance" if value is None or math.isinf(value) else \
            f"connection distance {value:g}"
    if key == "k":
        return "no k" if value is None else f"k={value}"
    return f"{key} {value}"


def planner_kind(direction: str) -> str:
    """What builds a roadmap of this ``direction`` ("directed" or "undirected")."""
    return ("e.g. PRM-RL, a learned policy's rollouts" if direction == "directed"
            else "e.g. PRM-SL, straight lines")


def file_settings(roadmap: Roadmap) -> dict:
    """The settings a saved roadmap was built with, keyed like :func:`load_for_reuse`'s."""
    return {
        "nodes": roadmap.n_nodes,
        "connection_distance": roadmap.params.connection_distance,
        "k": roadmap.params.k,
        "seed": roadmap.params.seed,
    }


def load_for_reuse(path: Path, planner: LocalPlanner, asked: dict, rebuild: bool
                   ) -> Roadmap | None:
    """The roadmap in ``path`` if it can serve this run, else None (build it).

    Args:
        path: the ``--roadmap`` file.
        planner: this run's local planner (its fingerprint names map and checker settings).
        asked: the settings given explicitly on the command line, among ``nodes``,
            ``connection_distance`` (metres; ``inf`` for none), ``k`` and ``seed``; the others
            are taken from the file.
        rebuild: ``--rebuild``: never reuse the file, build anew and overwrite it.

    Raises:
        RoadmapFileError: the file is unreadable, built for another map, or built with other
            settings than ``asked``, and ``rebuild`` is off.
    """
    path = Path(path)
    if rebuild or not path.exists():
        return None
    roadmap = Roadmap.load(path)
    if roadmap.fingerprint != planner.fingerprint() and roadmap.directed == planner.symmetric:
        held, wanted = (("a directed", "undirected") if roadmap.directed
                        else ("an undirected", "directed"))
        raise RoadmapFileError(
            f"{path} holds {held} roadmap built by another local planner "
            f"({planner_kind(held.split()[-1])}), but this run's local planner builds {wanted} "
            f"ones ({planner_kind(wanted)}); give the matching --local-planner, another "
            "--roadmap file, or add --rebuild to replace it")
    if roadmap.fingerprint != planner.fingerprint():
        raise RoadmapFileError(
            f"{path} was built for another map or checker settings (fingerprint "
            f"{roadmap.fingerprint[:12]}, this map {planner.fingerprint()[:12]}); add --rebuild "
            "to replace it or give another --roadmap file")
    have = file_settings(roadmap)
    differ = []
    for key, value in asked.items():
        if value is None or key not in have:
            continue
        if have[key] != value:
            differ.append((key, value))
    if differ:
        wanted = ", ".join(_describe(k, v) for k, v in differ)
        held = ", ".join(_describe(k, have[k]) for k, _ in differ)
        raise RoadmapFileError(
            f"{path} holds a roadmap with {held}, not the {wanted} asked for; add --rebuild to "
            "build it anew and overwrite the file, or leave those options out to use it")
    return roadmap


def reuse_or_build(path: Path | None, planner: LocalPlanner, asked: dict, rebuild: bool,
                   build: Callable[[], Roadmap], load: Callable | None = None
                   ) -> tuple[Roadmap, str, float]:
    """The roadmap of a planning command: ``path``'s when it can serve (:func:`load_for_reuse`),
    else ``build()``, saved to ``path`` when one is given (a roadmap is valid whatever the query
    finds: it is saved at once and kept on no path). ``load(path)``: how a file that can serve
    is read into the returned object (default: the checked plain roadmap itself; a lazy
    roadmap reads its cached verdicts too). ``build()``'s result needs only a ``save(path)``.

    Returns:
        the roadmap, where it came from (for the command's ``roadmap`` line) and the build time
        in seconds (0 when loaded).
    """
    roadmap = load_for_reuse(path, planner, asked, rebuild) if path is not None else None
    if roadmap is not None:
        return (roadmap if load is None else load(path)), f"loaded from {path}", 0.0
    t0 = time.perf_counter()
    roadmap = build()
    t_build = time.perf_counter() - t0
    origin = "built"
    if path is not None:
        roadmap.save(path)
        origin += f", saved to {path}"
    return roadmap, origin, t_build
