"""eval-controller's flights report their progress (flights ended, simulated time)."""

import io

import numpy as np

from cargo_prm.progress import Progress
from urban.controllers import PDController
from urban.dynamics import QuadLoadParams
from urban.evaluation import fly
from urban.swingfree import SwingFreeSim, TaskConfig


def test_flights_are_counted_as_they_end():
    task, params = TaskConfig(), QuadLoadParams()
    offsets = SwingFreeSim(1, params, task).random_goals(4, np.random.default_rng(0))
    stream = io.StringIO()
    progress = Progress(stream=stream, interval_s=0.0, terminal=False)
    result = fly(PDController(a_max=task.action_scale), offsets, 1, task, params, progress)
    lines = stream.getvalue().splitlines()
    assert lines[-1].startswith("pd: flying: done, 4 flights in")
    assert "simulated" in lines[-1]
    counts = [int(line.split(": ")[2].split("/")[0]) for line in lines[:-1]]
    assert counts == sorted(counts) and counts[-1] == 4  # non-decreasing, all flights end
    assert len(result.success) == 4
