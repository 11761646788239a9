"""``oracle_gain``: an analysis ceiling that READS THE TEST SET — never a robot's strategy.

Score of class ``c``: ``n_c · (1 - a_c)``, the test examples of ``c`` the learner now gets
wrong (``n_c`` test examples, ``a_c`` the learner's accuracy on them; 0 for a class it has not
learned), i.e. the most test accuracy more examples of ``c`` could add. Highest first; ties by
the seeded draw. It is a greedy oracle (one step ahead, by the current errors), not the best
order over the episode. Registered with ``reads_test_set``: the episode hands it the test set,
``--acs all`` leaves it out, and ``check_strategy`` expects its orders to follow the test labels.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from fiasco_sim.contracts import Learner, StrategyContext
from fiasco_sim.errors import FiascoError
from fiasco_sim.learning.acs import BaseStrategy, check_classes
from fiasco_sim.learning.strategies.feedback import learned_classes
from fiasco_sim.learning.strategy_registry import register_strategy
from fiasco_sim.learning.validation import label_key

__all__ = ["OracleGainStrategy"]


@register_strategy("oracle_gain", reads_test_set=True)
class OracleGainStrategy(BaseStrategy):
    """The classes with the most wrongly predicted test examples first (reads the test set)."""

    name = "oracle_gain"
    reads_test_set = True

    def scores(
        self,
        learner: Learner,
        classes: Sequence[object] | np.ndarray,
        context: StrategyContext | None,
    ) -> dict[object, float]:
        """``n_c · (1 - a_c)`` of every class of ``classes``."""
        if context is None or context.test_X is None or context.test_y is None:
            raise FiascoError(
                "oracle_gain reads the test set: its context must carry test_X and test_y"
            )
        keys = check_classes(classes)
        test_y = np.asarray(context.test_y)
        pred = np.asarray(learner.predict(context.test_X)) if learned_classes(learner) else None
        out = {}
        for k, c in zip(keys, np.asarray(classes), strict=True):
            mine = test_y == c
            right = 0 if pred is None else int(np.count_nonzero(pred[mine] == c))
            out[label_key(k)] = float(np.count_nonzero(mine) - right)
        return out

    def rank(
        self,
        learner: Learner,
        classes: Sequence[object] | np.ndarray,
        context: StrategyContext | None = None,
    ) -> np.ndarray:
        scores = self.scores(learner, classes, context)
        keys = check_classes(classes)
        return self._order(keys, np.zeros(len(keys)), np.array([-scores[k] for k in keys]))
