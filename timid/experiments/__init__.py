"""Experiments: a grid of (dataset, model, variant, task, seed) cells in, a tidy table out.

:mod:`~timid.experiments.grid` runs the cells through training (a finished cell
is read back, not rerun), :mod:`~timid.experiments.chapters` names each chapter's
cells, :mod:`~timid.experiments.stats` aggregates seeds and says when a difference
is a win, :mod:`~timid.experiments.shuffle` builds the shuffled-time control dataset
and :mod:`~timid.experiments.paper` holds the paper's published tables and checks
its claims against ours. The studies behind the committed tables of ``book/tables/``:
:mod:`~timid.experiments.sweep` (the training recipe), :mod:`~timid.experiments.pooling`
(the features), :mod:`~timid.experiments.signal` (the signal ladder),
:mod:`~timid.experiments.stability` (why seeds disagree) and
:mod:`~timid.experiments.scale` (a profile's executions sampled without rendering).
"""
