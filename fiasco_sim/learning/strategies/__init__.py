"""ACS strategies beyond the paper's four statistics (docs/learning.md).

Every module in this package is imported when the strategy registry is first read
(:mod:`fiasco_sim.learning.strategy_registry`), so a new strategy is one new file here with a
class decorated by :func:`~fiasco_sim.learning.strategy_registry.register_strategy`:

* :mod:`.feedback` — from the learner's prequential feedback: ``high_prequential_error``,
  ``high_confusion``, ``learning_progress``, and from its margins ``low_margin``;
* :mod:`.fusion` — ``combined`` (weighted fusion of normalised ranks) and ``bandit`` (an online
  choice of one member strategy per update);
* :mod:`.oracle` — ``oracle_gain``, an analysis ceiling that reads the test set (never in
  ``--acs all``).
"""
