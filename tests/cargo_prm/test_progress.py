"""Progress reporting: plain periodic lines off a terminal, a tqdm bar on one, quiet: none."""

import io

import numpy as np

from cargo_prm.progress import Progress
from cargo_prm.roadmap import Roadmap


class FakeClock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def test_plain_lines_every_interval_with_rate_and_eta():
    stream, clock = io.StringIO(), FakeClock()
    progress = Progress(stream=stream, interval_s=5.0, terminal=False, clock=clock)
    with progress.task("validating edges", total=100, unit="edges") as task:
        clock.now = 2.0
        task.update(10)  # before the first interval: nothing
        assert stream.getvalue() == ""
        clock.now = 5.0
        task.update(15, note="20 kept")
        clock.now = 6.0
        task.update(25)  # within the interval of the last line: nothing new
        clock.now = 10.0
        task.update(50)
    lines = stream.getvalue().splitlines()
    assert lines[0] == "validating edges: 25/100 edges (25%), 5.0 edges/s, ETA 15 s, 20 kept"
    assert lines[1].startswith("validating edges: 100/100 edges (100%), 10.0 edges/s, elapsed")
    assert lines[2] == "validating edges: done, 100 edges in 10 s (10.0 edges/s), 20 kept"
    assert len(lines) == 3


def test_quick_stage_leaves_no_line_and_quiet_says_nothing():
    stream, clock = io.StringIO(), FakeClock()
    with Progress(stream=stream, terminal=False, clock=clock).task("x", 3) as task:
        clock.now = 1.0
        task.update(3)
    assert stream.getvalue() == ""
    clock.now = 0.0
    with Progress(stream=stream, quiet=True, terminal=True, clock=clock).task("x", 3) as task:
        clock.now = 100.0
        task.update(3)
    assert stream.getvalue() == ""


def test_failed_stage_says_stopped_and_unknown_total_has_no_eta():
    stream, clock = io.StringIO(), FakeClock()
    try:
        with Progress(stream=stream, terminal=False, clock=clock).task("pairs", unit="pairs") as t:
            clock.now = 7.0
            t.update(70)
            raise RuntimeError("boom")
    except RuntimeError:
        pass
    lines = stream.getvalue().splitlines()
    assert lines[0] == "pairs: 70 pairs, 10.0 pairs/s, elapsed 7 s"
    assert lines[1] == "pairs: stopped, 70 pairs in 7 s (10.0 pairs/s)"


def test_terminal_bar_shows_count_and_rate():
    stream = io.StringIO()
    with Progress(stream=stream, terminal=True).task("sampling", total=4, unit="nodes") as task:
        task._bar.delay = 0  # show at once
        for _ in range(4):
            task.update(1)
    text = stream.getvalue()
    assert "sampling" in text and "4/4" in text and "nodes/s" in text


def test_roadmap_build_reports_every_candidate_edge():
    from cargo_prm.local_planner import StraightLine
    from cargo_prm.space import Space

    class Free:
        def points_free(self, p):
            return np.ones(len(p), dtype=bool)

        def segments_free(self, a, b):
            return np.linalg.norm(a - b, axis=1) < 0.3

        def fingerprint(self):
            return "free"

    space = Space(np.zeros(2), np.ones(2))
    stream, clock = io.StringIO(), FakeClock()
    progress = Progress(stream=stream, interval_s=0.0, terminal=False, clock=clock)
    roadmap = Roadmap.build(space, StraightLine(space, Free()), 300, connection_distance=0.5,
                            progress=progress)
    text = stream.getvalue()
    cand = roadmap.stats["candidates"]
    assert f"validating edges: done, {cand:,} edges" in text
    assert f"{roadmap.n_edges:,} kept" in text
    assert "sampling free nodes: done, 300 nodes" in text
