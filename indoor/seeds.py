"""Seeds of the indoor PRM-RL evaluation: which were looked at while choosing settings, which
give the reported figures (disjoint; tested)."""

PRM_SELECTION_SEEDS = (0, 1, 2)  # eval-prm seeds looked at while choosing its settings
PRM_REPORT_SEED = 3  # eval-prm's default: the README's figures
