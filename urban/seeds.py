"""The seeds of the swing-free agent's experiments, declared once: which may be looked at while
training and choosing settings, and which are kept for the figures that get reported.

* ``TRAINING_SEEDS``: training runs, demonstrations, DAgger and shield-distillation flights, and
  every seed used during development before this split was declared (the old benchmark's seed
  0 and 1-4, the shield's selection seeds 100-102, the tests' seeds): all below 10,000.
* ``SELECTION_SEEDS``: evaluations that choose settings and checkpoints
  (``tools/train_swingfree.py``'s 12345 included).
* ``REPORT_SEEDS``: the README's per-condition figures, never used to choose anything.

An evaluation flies the tasks of seed ``s`` with the noise, wind and gusts of seed ``s + 1``,
so each report seed below is even and its successor lies in the same set.
"""

from __future__ import annotations

TRAINING_SEEDS = range(0, 10_000)
SELECTION_SEEDS = range(10_000, 20_000)
REPORT_SEEDS = range(1_000_000, 1_100_000)

SEED_SETS = {"training": TRAINING_SEEDS, "selection": SELECTION_SEEDS, "report": REPORT_SEEDS}
_CONDITION_STRIDE = 1_000  # seeds per condition within a set


def condition_seed(condition_index: int, kind: str = "report", replicate: int = 0) -> int:
    """The task seed of condition number ``condition_index`` (its place in
    :data:`urban.conditions.CONDITIONS`) in the ``kind`` set, replicate ``replicate`` (< 500);
    the noise uses the next seed."""
    if kind not in ("selection", "report"):
        raise ValueError(f"condition seeds are 'selection' or 'report', not {kind!r}")
    if not 0 <= replicate < _CONDITION_STRIDE // 2:
        raise ValueError(f"replicate must be 0-{_CONDITION_STRIDE // 2 - 1}")
    seeds = SEED_SETS[kind]
    seed = seeds.start + _CONDITION_STRIDE * condition_index + 2 * replicate
    if seed + 1 not in seeds:
        raise ValueError(f"condition {condition_index} has no {kind} seed")
    return seed


def seed_kind(seed: int) -> str:
    """Which declared set ``seed`` belongs to ('training', 'selection', 'report' or
    'undeclared')."""
    for kind, seeds in SEED_SETS.items():
        if seed in seeds:
            return kind
    return "undeclared"


# ``cargo-prm urban eval-prm`` (issue 11): its settings (connection distance, the lazy estimate's
# speed, the rollouts, the validation margins: seed 10,260) were chosen on PRM_SELECTION_SEEDS;
# its README figures come from PRM_REPORT_SEED (with PRM_REPORT_SEED + 1 for the flights'
# noise), away from the condition seeds of ``condition_seed`` (1,000,000 + 1,000 x condition).
PRM_SELECTION_SEEDS = range(10_100, 10_300)
PRM_REPORT_SEED = 1_050_000
PRM_REPORT_SEEDS = (PRM_REPORT_SEED, 1_050_002,  # the README's two early runs (40 + 60 queries)
                    1_050_004,  # the run after the validation margins (never looked at before)
                    1_050_006,  # the run after the end rules and bridge nodes (session 8;
                    # never looked at before its run; the settings were checked on selection
                    # seed 10,264)
                    1_050_008)  # a second run of the same code (session 8), declared before
# it ran, so that the >= 99% figure rests on 200 queries, not 100
