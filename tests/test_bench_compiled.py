"""The compiled OMPL comparison builds the very same roadmap as cargo_prm from the same samples
(slow: compiles tools/ompl_harness.cpp; needs Debian's libompl-dev and libfcl-dev)."""

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_ompl_cpp_prm_on_the_same_samples_gives_the_same_edges_and_path():
    if not sorted(Path("/usr/include").glob("ompl-*")) or not Path("/usr/include/fcl").is_dir():
        pytest.skip("libompl-dev and libfcl-dev are not installed (make bench installs them)")
    sys.path.insert(0, str(ROOT / "tools"))
    import bench_compiled

    bench_compiled.ensure_harness()
    figures = bench_compiled.indoor_case(bench_compiled.INDOOR[0], seeds=2, python_ompl=False)
    assert figures["same_edges_as_exact"]
    ours, theirs = figures["cargo_prm"], figures["OMPL C++, exact traversal"]
    assert ours["edges"] == theirs["edges"] and ours["checks"] == theirs["checks"]
    assert ours["length"] == pytest.approx(theirs["length"], rel=1e-6)  # printed with 6 decimals
    urban = bench_compiled.urban_case(300, 100.0, seeds=1)
    assert urban["same_edges_fcl"]
    per_check = urban["fcl_only_over_ompl"]["time_per_check"]
    assert 0 < per_check[0] <= per_check[1] <= per_check[2]  # printed by the script itself
