"""Evaluation conditions of the swing-free agent: one :class:`urban.swingfree.TaskConfig`
preset per name (``cargo-prm urban eval-controller --condition``).

Every preset observes the arrival kind and the band (``obs_extras``: older policies read their
first 15 entries) and applies the dwell rule: an at-rest arrival counts only once its success
conditions have held for ``DWELL_S`` seconds in a row. Apart from that:

* ``baseline``: the shipped policy's training task: rest to rest, goals 2-15 m away, steady
  wind up to 1.5 m/s, sensor and actuation noise, the nominal 0.3 kg load on 0.8 m;
* ``long-hops``: goals 15-60 m away (time limit 60 s);
* ``moving-start``: every flight starts in motion: speed up to the cruise speed (3 m/s) in any
  direction, the load swinging with an amplitude up to 80% of the bound, an achieved
  acceleration up to the action range (2 m/s^2); in the evaluation half the flights instead
  start from states an executive leaves at a waypoint switch
  (:func:`urban.evaluation.switch_states`);
* ``wind-gusts``: steady wind up to 3 m/s plus Ornstein-Uhlenbeck gusts of 0.75 m/s standard
  deviation (half vertically) and 2 s correlation time (0.75 m/s is MIL-F-8785C's light
  turbulence near the ground, sigma_w = 0.1 W20 with W20 = 7.7 m/s);
* ``heavy-load``: load 0.2-0.6 kg and cable 0.6-1.5 m per flight, not observed;
* ``pass-through``: every goal is a pass-through waypoint (within 1 m, swing under the bound,
  speed at most the cruise speed);
* ``near-limits``: every goal lies 0.5-2 m under the quadrotor's ceiling or over the load's
  floor; crossing either is a violation.

``training_task`` is the whole chained-flight distribution mixed, for retraining.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from cargo_prm.errors import InputError
from urban.swingfree import TaskConfig

CONDITIONS = ("baseline", "long-hops", "moving-start", "wind-gusts", "heavy-load",
              "pass-through", "near-limits")
DWELL_S = 1.0
CRUISE_SPEED = 3.0  # m/s
GUST_STD, GUST_TAU = 0.75, 2.0  # m/s, s
STRONG_WIND = 3.0  # m/s


def condition_task(name: str, wind: float | None = None,
                   base: TaskConfig | None = None) -> TaskConfig:
    """The task of condition ``name``; ``wind`` (m/s) overrides its steady wind's maximum."""
    base = base or TaskConfig()
    task = replace(base, dwell=DWELL_S, obs_extras=True, cruise_speed=CRUISE_SPEED)
    if name == "baseline":
        pass
    elif name == "long-hops":
        task = replace(task, min_distance=15.0, max_distance=60.0, time_limit=60.0)
    elif name == "moving-start":
        task = replace(task, moving_fraction=1.0, start_speed_max=CRUISE_SPEED,
                       start_swing_max=0.8 * task.swing_bound,
                       start_acc_max=task.action_scale)
    elif name == "wind-gusts":
        task = replace(task, wind_max=STRONG_WIND, gust_std=GUST_STD, gust_tau=GUST_TAU)
    elif name == "heavy-load":
        task = replace(task, load_range=(0.2, 0.6), cable_range=(0.6, 1.5))
    elif name == "pass-through":
        task = replace(task, pass_fraction=1.0)
    elif name == "near-limits":
        task = replace(task, near_limit_fraction=1.0)
    else:
        raise InputError(f"unknown condition {name!r}; choose one of {', '.join(CONDITIONS)} "
                         "or all")
    if wind is not None:
        if not np.isfinite(wind) or wind < 0:
            raise InputError(f"--wind {wind} must be a wind speed of 0 m/s or more")
        task = replace(task, wind_max=float(wind))
    return task


def training_task(base: TaskConfig | None = None) -> TaskConfig:
    """Every condition mixed: hops 2-60 m, half the starts moving, half the goals
    pass-through, wind up to 3 m/s with gusts, load 0.2-0.6 kg on 0.6-1.5 m, a fifth of the
    goals next to a band limit."""
    base = base or TaskConfig()
    return replace(base, dwell=DWELL_S, obs_extras=True, cruise_speed=CRUISE_SPEED,
                   max_distance=60.0, time_limit=60.0, moving_fraction=0.5,
                   start_speed_max=CRUISE_SPEED, start_swing_max=0.8 * base.swing_bound,
                   start_acc_max=base.action_scale, pass_fraction=0.5, wind_max=STRONG_WIND,
                   gust_std=GUST_STD, gust_tau=GUST_TAU, load_range=(0.2, 0.6),
                   cable_range=(0.6, 1.5), near_limit_fraction=0.2)
