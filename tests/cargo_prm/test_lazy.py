"""Lazy validation: same answers as eager validation, far fewer edges validated, verdicts cached
in the roadmap file."""

import numpy as np
import pytest

from cargo_prm import EdgeBatch, NoPathError, Roadmap, Space, StraightLine, query
from cargo_prm.errors import InputError, RoadmapFileError
from cargo_prm.lazy import EdgeEstimate, LazyRoadmap, QueryStats, lazy_query
from tests.conftest import DiscWorld


class FlakyPlanner(StraightLine):
    """Straight lines whose success rate drops to 0.7 for edges ending below y = 4.5 (a
    stand-in for a stochastic agent): the fastest path is not the most reliable."""

    def __init__(self, space, checker):
        super().__init__(space, checker)
        self.calls = 0
        self.edges_judged = 0

    def connect(self, a, b):
        self.calls += 1
        self.edges_judged += len(np.atleast_2d(a))
        batch = super().connect(a, b)
        b = np.atleast_2d(b)
        rate = np.where(b[:, 1] < 4.5, 0.7, 1.0) * batch.ok
        return EdgeBatch(batch.ok, batch.cost, rate)

    def fingerprint(self):
        return "flaky|" + super().fingerprint()


@pytest.fixture
def flaky():
    space = Space(np.array([0.0, 0.0]), np.array([10.0, 10.0]))
    checker = DiscWorld([[5.0, 5.0], [2.0, 8.0]], [2.0, 1.0])
    return space, FlakyPlanner(space, checker)


QUERIES = [([1.0, 1.0], [9.0, 9.0]), ([0.5, 5.0], [9.5, 5.0]), ([1.0, 9.5], [9.0, 0.5]),
           ([8.0, 2.0], [2.0, 6.0])]


def _same_path_value(a, b):
    assert a.success_probability == pytest.approx(b.success_probability, rel=1e-9)
    assert a.cost == pytest.approx(b.cost, rel=1e-9)


@pytest.mark.parametrize("paths_per_round", [1, 3])
def test_lazy_answers_as_eager_on_a_stochastic_planner(flaky, paths_per_round):
    space, planner = flaky
    eager = Roadmap.build(space, planner, 150, connection_distance=2.0, seed=1)
    lazy = LazyRoadmap.build(space, planner, 150, connection_distance=2.0, seed=1)
    assert np.array_equal(lazy.base.nodes, eager.nodes)
    asked = [(s, g, o) for s, g in QUERIES for o in ("cost", "reliability")]
    want = [query(eager, planner, s, g, objective=o) for s, g, o in asked]
    planner.calls = 0
    stats = QueryStats()
    for (start, goal, objective), path in zip(asked, want, strict=True):
        _same_path_value(path, lazy_query(lazy, planner, start, goal, objective=objective,
                                          stats=stats, paths_per_round=paths_per_round))
    assert lazy.n_validated < 0.5 * lazy.n_candidates
    # one planner batch per round, but the last of each query (its path is fully judged)
    assert planner.calls == stats.rounds - len(asked)


def test_reliability_floor_gives_the_fastest_path_above_it(flaky):
    space, planner = flaky
    lazy = LazyRoadmap.build(space, planner, 150, connection_distance=2.0, seed=1)
    full = LazyRoadmap.build(space, planner, 150, connection_distance=2.0, seed=1)
    full.validate_all(planner)
    start, goal = [0.5, 5.0], [9.5, 5.0]  # the fast way runs through the flaky half
    fastest = lazy_query(full, planner, start, goal)
    assert fastest.success_probability < 0.5
    for floor in (0.5, 0.9, 0.99):
        a = lazy_query(lazy, planner, start, goal, min_reliability=floor)
        b = lazy_query(full, planner, start, goal, min_reliability=floor)
        assert a.success_probability >= floor and b.success_probability >= floor
        _same_path_value(a, b)
        assert a.cost >= fastest.cost
    with pytest.raises(InputError, match="objective cost"):
        lazy_query(lazy, planner, start, goal, objective="reliability", min_reliability=0.9)


def test_eager_validation_equals_a_full_build(flaky):
    space, planner = flaky
    eager = Roadmap.build(space, planner, 120, connection_distance=2.0, seed=4)
    lazy = LazyRoadmap.build(space, planner, 120, connection_distance=2.0, seed=4)
    assert lazy.validate_all(planner) == lazy.n_candidates and lazy.complete
    full = lazy.validated_roadmap()
    assert np.array_equal(full.edges, eager.edges)
    assert np.array_equal(full.cost, eager.cost)
    assert np.array_equal(full.success_rate, eager.success_rate)
    assert lazy.validate_all(planner) == 0  # nothing left to do


def test_verdicts_are_cached_in_the_file(flaky, tmp_path):
    space, planner = flaky
    lazy = LazyRoadmap.build(space, planner, 150, connection_distance=2.0, seed=1)
    first = lazy_query(lazy, planner, *QUERIES[0])
    path = tmp_path / "lazy.npz"
    lazy.save(path)
    again = LazyRoadmap.load(path, planner.fingerprint())
    for key in ("validated", "ok", "cost", "success_rate"):
        assert np.array_equal(getattr(again, key), getattr(lazy, key))
    stats = QueryStats()
    _same_path_value(lazy_query(again, planner, *QUERIES[0], stats=stats), first)
    assert stats.validated_roadmap_edges == 0  # every edge it needs was judged before
    # a reader that knows nothing of laziness sees only validated, accepted edges
    plain = Roadmap.load(path)
    assert plain.n_edges == int((lazy.validated & lazy.ok).sum()) < lazy.n_candidates
    assert np.all(np.isfinite(plain.cost))
    # an eager file reads as a complete lazy roadmap
    eager = Roadmap.build(space, planner, 60, connection_distance=2.0, seed=2)
    eager.save(tmp_path / "eager.npz")
    complete = LazyRoadmap.load(tmp_path / "eager.npz")
    assert complete.complete and complete.n_candidates == eager.n_edges


def test_damaged_verdicts_are_refused(flaky, tmp_path):
    space, planner = flaky
    lazy = LazyRoadmap.build(space, planner, 40, connection_distance=2.0, seed=1)
    lazy_query(lazy, planner, *QUERIES[0])
    lazy.save(tmp_path / "good.npz")
    with np.load(tmp_path / "good.npz") as z:
        arrays = dict(z)
    ok = arrays["candidate_ok"]  # verdicts that no longer match the plain edges beside them
    np.savez(tmp_path / "bad.npz", **{**arrays, "candidate_ok": ~ok})
    np.savez(tmp_path / "short.npz",
             **{**arrays, "candidate_edges": arrays["candidate_edges"][:-1]})
    for name in ("bad.npz", "short.npz"):
        with pytest.raises(RoadmapFileError, match="damaged"):
            LazyRoadmap.load(tmp_path / name)


def test_rejections_force_a_detour_and_no_path_is_reported(disc_world):
    space, checker, planner = disc_world
    # blind geometry: every pair within 2 m is a candidate, walls included
    lazy = LazyRoadmap.build(space, planner, 200, connection_distance=3.0, seed=0)
    eager = Roadmap.build(space, planner, 200, connection_distance=3.0, seed=0)
    stats = QueryStats()
    path = lazy_query(lazy, planner, [1.0, 5.0], [9.0, 5.0], stats=stats)
    assert stats.rejected > 0 and stats.rounds > 1
    assert checker.segments_free(path.waypoints[:-1], path.waypoints[1:]).all()
    _same_path_value(path, query(eager, planner, [1.0, 5.0], [9.0, 5.0]))
    with pytest.raises(NoPathError):
        walled = DiscWorld([[5.0, 5.0]], [4.6])  # a ring of free space too thin for nodes
        wp = StraightLine(space, walled)
        tiny = LazyRoadmap.build(space, wp, 5, connection_distance=0.5, seed=0)
        lazy_query(tiny, wp, [0.2, 0.2], [9.8, 9.8])


def test_straight_prefilter_only_when_the_estimate_says_so(disc_world):
    space, checker, planner = disc_world
    blind = LazyRoadmap.build(space, planner, 150, connection_distance=2.0, seed=0)
    straight = LazyRoadmap.build(space, planner, 150, connection_distance=2.0, seed=0,
                                 estimate=EdgeEstimate(prefilter=True))
    eager = Roadmap.build(space, planner, 150, connection_distance=2.0, seed=0)
    assert straight.n_candidates == eager.n_edges < blind.n_candidates


def test_time_estimate_never_exceeds_the_speed_bound():
    space = Space(np.array([0.0, 0.0]), np.array([10.0, 10.0]))
    planner = StraightLine(space, DiscWorld([[50.0, 50.0]], [1.0]))
    est = EdgeEstimate(speed=0.5, goal_radius=0.3)
    t = est.cost(planner, np.array([[0.0, 0.0], [0.0, 0.0]]), np.array([[3.3, 0.0], [0.1, 0]]))
    assert t == pytest.approx([6.0, 0.0])
    floor = EdgeEstimate(speed=0.5, goal_radius=0.3, min_cost=0.1)
    assert floor.cost(planner, np.zeros((1, 2)), np.array([[0.1, 0.0]])) == pytest.approx([0.1])
    with pytest.raises(InputError):
        EdgeEstimate(speed=0.0)


def test_a_lazy_query_reports_its_rounds(flaky):
    import io

    from cargo_prm.progress import Progress

    space, planner = flaky
    lazy = LazyRoadmap.build(space, planner, 150, connection_distance=2.0, seed=1)
    stream = io.StringIO()
    stats = QueryStats()
    lazy_query(lazy, planner, *QUERIES[1], stats=stats,
               progress=Progress(stream=stream, interval_s=0.0, terminal=False))
    lines = stream.getvalue().splitlines()
    assert len(lines) >= stats.rounds - 1 and "rejected" in lines[-1]
    assert f"{stats.validated_roadmap_edges + stats.validated_attach_edges} edges" in lines[-1]


def test_prefer_judged_keeps_the_reliability_and_validates_less(flaky):
    space, planner = flaky
    eager = Roadmap.build(space, planner, 150, connection_distance=2.0, seed=1)
    tied = LazyRoadmap.build(space, planner, 150, connection_distance=2.0, seed=1)
    exact = LazyRoadmap.build(space, planner, 150, connection_distance=2.0, seed=1)
    estimate = EdgeEstimate(speed=10.0)  # a loose (low) estimate: many ties to explore
    for start, goal in QUERIES:
        want = query(eager, planner, start, goal, objective="reliability")
        got = lazy_query(tied, planner, start, goal, objective="reliability",
                         estimate=estimate, prefer_judged=True)
        also = lazy_query(exact, planner, start, goal, objective="reliability",
                          estimate=estimate)
        assert got.success_probability == pytest.approx(want.success_probability, rel=1e-9)
        _same_path_value(also, want)  # without it: eager's tie-break by cost too
        assert got.cost >= want.cost - 1e-9
    assert tied.n_validated < exact.n_validated
