"""Strategies made of other registered strategies: ``combined`` and ``bandit``.

* ``combined`` — weighted fusion of normalised ranks: each member ``m`` (weight ``w_m``) ranks
  all ``n`` classes; class ``c`` at position ``p_m(c)`` (0 = most wanted) gets
  ``r_m(c) = p_m(c) / (n - 1)``; the fused score ``Σ_m w_m r_m(c) / Σ_m w_m`` is ordered lowest
  first, ties by the seeded draw. Settings ``members`` (registered strategy names) and
  ``weights`` (one number >= 0 each, not all 0).
* ``bandit`` — an online choice: at every ranking it picks one member and uses its order.
  Reward (what the robot observes): when a class ``c`` is collected again, the change of its
  prequential accuracy since its previous collection, ``Δ_c = acc_now(c) - acc_prev(c)``,
  credited to the member whose order governed that previous collection (the one whose data the
  learner learned in between), as a fractional Bernoulli reward ``(Δ_c + 1) / 2``.
  ``policy = "thompson"``: draw ``θ_k ~ Beta(α + S_k, β + F_k)`` per member (``S_k``, ``F_k``:
  summed rewards and their complements), pick the largest; ``"ucb"``: pick the largest
  ``S_k / N_k + ucb_c · sqrt(ln N / N_k)`` (an untried member first). All draws from the
  strategy's seeded stream. :attr:`BanditStrategy.choices` keeps the member picked each time.

Members are built with their default settings, each seeded from this strategy's seed and its
name. A member may not itself be ``combined`` or ``bandit``, nor read the test set.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from fiasco_sim.constraints import Finite, Interval, Options
from fiasco_sim.contracts import Learner, StrategyContext
from fiasco_sim.errors import ConfigError
from fiasco_sim.learning.acs import BaseStrategy, check_classes
from fiasco_sim.learning.strategy_registry import (
    Settings,
    make_strategy,
    register_strategy,
    strategy_names,
    strategy_spec,
)
from fiasco_sim.learning.validation import label_key
from fiasco_sim.seeding import derive_rng

__all__ = ["BanditStrategy", "CombinedStrategy"]

_COMPOSITES = ("combined", "bandit")


class _Members:
    """A non-empty list of distinct registered strategy names, none composite nor reading the test
    set."""

    def holds(self, value: object) -> bool:
        if not isinstance(value, (list, tuple)) or not value or len(set(value)) != len(value):
            return False
        names = strategy_names(every=True)
        return all(
            isinstance(v, str)
            and v in names
            and v not in _COMPOSITES
            and not strategy_spec(v).reads_test_set
            for v in value
        )

    def describe(self, value: object) -> str:
        allowed = [n for n in strategy_names() if n not in _COMPOSITES]
        return f"a non-empty list of distinct strategies from {', '.join(allowed)}"


def _check_weights(values: Settings, prefix: str) -> None:
    weights, members = values["weights"], values["members"]
    # both passed their constraints (Finite, _Members) before this check runs
    assert isinstance(weights, (list, tuple)) and isinstance(members, (list, tuple))
    if (
        len(weights) != len(members)
        or any(
            isinstance(w, bool) or not isinstance(w, (int, float)) or not math.isfinite(w) or w < 0
            for w in weights
        )
        or sum(weights) <= 0
    ):
        raise ConfigError(
            f"{prefix}.weights: must be one number >= 0 per member ({len(members)}), not all 0, "
            f"got {list(weights)!r}"
        )


def _member_requirements(values: Settings) -> tuple[tuple[tuple[str, ...], ...], bool]:
    needs: list[tuple[str, ...]] = []
    feedback = False
    members = values["members"]
    assert isinstance(members, (list, tuple))  # passed _Members before the needs are resolved
    for name in members:
        spec_needs, spec_feedback = strategy_spec(name).requirements()
        needs += [g for g in spec_needs if g not in needs]
        feedback = feedback or spec_feedback
    return tuple(needs), feedback


class _Composite(BaseStrategy):
    def __init__(self, random_state: int | None, members: Sequence[str]) -> None:
        super().__init__(random_state)
        self.members = [str(m) for m in members]
        self._strategies = [
            make_strategy(
                m, int(derive_rng(self.random_state, "acs", self.name, m).integers(2**31))
            )
            for m in self.members
        ]
        self.uses_feedback = any(s.uses_feedback for s in self._strategies)


@register_strategy(
    "combined",
    options={
        "members": (("low_class_weight", "high_prequential_error"), [_Members()]),
        "weights": ((1.0, 1.0), [Finite()]),
    },
    check_options=_check_weights,
    resolve=_member_requirements,
)
class CombinedStrategy(_Composite):
    """Weighted fusion of the normalised ranks of registered strategies (module docstring)."""

    name = "combined"

    def __init__(
        self,
        random_state: int | None = 0,
        members: Sequence[str] = ("low_class_weight", "high_prequential_error"),
        weights: Sequence[float] = (1.0, 1.0),
    ) -> None:
        super().__init__(random_state, members)
        self.weights = [float(w) for w in weights]

    def fused(
        self,
        learner: Learner,
        classes: Sequence[object] | np.ndarray,
        context: StrategyContext | None,
    ) -> dict[object, float]:
        """The fused normalised rank of every class (0: every member wants it most)."""
        keys = check_classes(classes)
        n = len(keys)
        total = {k: 0.0 for k in keys}
        for w, strategy in zip(self.weights, self._strategies, strict=True):
            order = strategy.rank(learner, classes, context)
            for p, c in enumerate(order):
                total[label_key(c)] += w * (p / (n - 1) if n > 1 else 0.0)
        return {k: v / sum(self.weights) for k, v in total.items()}

    def rank(
        self,
        learner: Learner,
        classes: Sequence[object] | np.ndarray,
        context: StrategyContext | None = None,
    ) -> np.ndarray:
        fused = self.fused(learner, classes, context)
        keys = check_classes(classes)
        return self._order(keys, np.zeros(len(keys)), np.array([fused[k] for k in keys]))


@register_strategy(
    "bandit",
    options={
        "members": (
            ("low_class_weight", "high_prequential_error", "high_confusion", "low_margin"),
            [_Members()],
        ),
        "policy": ("thompson", [Options(lambda: ("thompson", "ucb"), "bandit policy")]),
        "ucb_c": (1.0, [Interval(float, 0, None, closed="left")]),
    },
    resolve=lambda values: (_member_requirements(values)[0], True),
)
class BanditStrategy(_Composite):
    """Picks one member strategy per ranking by Thompson sampling or UCB (module docstring)."""

    name = "bandit"
    uses_feedback = True

    def __init__(
        self,
        random_state: int | None = 0,
        members: Sequence[str] = (
            "low_class_weight",
            "high_prequential_error",
            "high_confusion",
            "low_margin",
        ),
        policy: str = "thompson",
        ucb_c: float = 1.0,
    ) -> None:
        super().__init__(random_state, members)
        self.uses_feedback = True
        self.policy, self.ucb_c = policy, float(ucb_c)
        #: (feedback batches seen when it picked, the member index picked), one per ranking
        self.choices: list[tuple[int, int]] = []

    def rewards(self, context: StrategyContext | None) -> tuple[np.ndarray, np.ndarray]:
        """Summed rewards ``S_k`` and their count ``N_k`` per member from the feedback so far."""
        k = len(self._strategies)
        s, n = np.zeros(k), np.zeros(k)
        feedback = context.feedback if context is not None else ()
        governed = []  # the member whose order governed the collection of each feedback batch
        for i in range(len(feedback)):
            picks = [m for seen, m in self.choices if seen <= i]
            governed.append(picks[-1] if picks else None)
        last: dict[object, tuple[float, int | None]] = {}
        for i, f in enumerate(feedback):
            labels, pred = np.asarray(f.labels), np.asarray(f.predictions)
            for c in np.unique(labels):
                key = label_key(c)
                acc = float(np.mean(pred[labels == c] == c))
                if key in last and last[key][1] is not None:
                    member = last[key][1]
                    assert member is not None
                    s[member] += (acc - last[key][0] + 1.0) / 2.0
                    n[member] += 1.0
                last[key] = (acc, governed[i])
        return s, n

    def pick(self, context: StrategyContext | None) -> int:
        """The member to follow now."""
        s, n = self.rewards(context)
        if self.policy == "thompson":
            return int(np.argmax(self._rng.beta(1.0 + s, 1.0 + (n - s))))
        untried = np.flatnonzero(n == 0)
        if untried.size:
            return int(untried[self._rng.integers(untried.size)])
        value = s / n + self.ucb_c * np.sqrt(math.log(n.sum()) / n)
        best = np.flatnonzero(value == value.max())
        return int(best[self._rng.integers(best.size)])

    def choice_record(self) -> dict[str, list[object]]:
        """Per ranking (the first at the episode's start, then one per interval or request): the
        feedback batches seen and the member followed (``ReportsChoices``, for the record)."""
        return {
            "members": list(self.members),
            "feedback_seen": [seen for seen, _ in self.choices],
            "member": [self.members[m] for _, m in self.choices],
        }

    def rank(
        self,
        learner: Learner,
        classes: Sequence[object] | np.ndarray,
        context: StrategyContext | None = None,
    ) -> np.ndarray:
        member = self.pick(context)
        self.choices.append((len(context.feedback) if context is not None else 0, member))
        return np.asarray(self._strategies[member].rank(learner, classes, context))
