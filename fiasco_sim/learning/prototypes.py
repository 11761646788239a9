"""What CEC and FACT share on frozen features: a torch embedding head, cosine prototypes, seeding.

Both methods train an embedding head in the *first session* (the first ``partial_fit``; in
an episode the initial set), then keep it fixed. The head is a residual two-layer MLP on the
L2-normalised frozen features z: ``e = z + post(ReLU(pre(z)))`` (``d → hidden_dim → d``,
``post`` zero-initialised, so training starts from the pretrained features — the analogue of
both papers fine-tuning an ImageNet-pretrained backbone on CUB rather than training from
scratch; the hidden layer is FACT's manifold-mixup point). Every class is represented by the
mean of its embedded training vectors (both codes' ``replace_base_fc`` for the first session's
classes and ``update_fc_avg`` for later ones); a class that returns in a later batch updates its
running mean. The learner therefore keeps, per class, the float64 sum of its embeddings and a
count (d + 1 numbers), plus the head's parameters: no training vectors. The first session's
vectors are held only during the ``partial_fit`` call that trains on them.

Torch runs on the CPU with one thread, deterministic algorithms, and a global RNG forked and
seeded from ``derive_rng(random_state, <method>, ...)`` for the duration of each call, so the
same seed gives bit-identical predictions and the caller's torch state is left untouched.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING, ClassVar, Protocol

import numpy as np

from fiasco_sim.constraints import ConstraintTable, Interval, check_values
from fiasco_sim.contracts import HasClusterSpace
from fiasco_sim.learning.base import IncrementalClassifier
from fiasco_sim.learning.clusters import ClusterSpace
from fiasco_sim.seeding import derive_rng
from fiasco_sim.threads import torch_threads

if TYPE_CHECKING:  # torch is imported where it runs (oracle runs never pay for it)
    from types import ModuleType

    from torch import Tensor
    from torch.optim import Optimizer


class TorchModule(Protocol):
    """What the learners use of a torch ``nn.Module`` they built (its tensors, its mode)."""

    training: bool

    def parameters(self) -> Iterator[Tensor]: ...

    def buffers(self) -> Iterator[Tensor]: ...

    def train(self) -> object: ...

    def eval(self) -> object: ...


class EmbeddingHead(TorchModule, Protocol):
    """The residual embedding MLP of :func:`make_head`."""

    def __call__(self, x: Tensor) -> Tensor: ...

    def mixed(self, x: Tensor, perm: Tensor, lam: float) -> Tensor: ...


@contextmanager
def torch_session(seed: int) -> Iterator[ModuleType]:
    """One CPU thread, deterministic algorithms, global RNG seeded with ``seed``; all restored
    after."""
    import torch

    deterministic = torch.are_deterministic_algorithms_enabled()
    with torch_threads(1):
        torch.use_deterministic_algorithms(True)
        try:
            with torch.random.fork_rng(devices=[]):
                torch.manual_seed(int(seed))
                yield torch
        finally:
            torch.use_deterministic_algorithms(deterministic)


def make_head(n_features: int, hidden_dim: int) -> EmbeddingHead:
    """The residual embedding MLP ``e = z + post(relu(pre(z)))`` with ``post`` zero-initialised."""
    from torch import nn

    class EmbeddingHead(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.pre = nn.Sequential(nn.Linear(n_features, hidden_dim), nn.ReLU())
            self.post = nn.Linear(hidden_dim, n_features)
            nn.init.zeros_(self.post.weight)
            nn.init.zeros_(self.post.bias)

        def forward(self, x: Tensor) -> Tensor:
            out: Tensor = x + self.post(self.pre(x))
            return out

        def mixed(self, x: Tensor, perm: Tensor, lam: float) -> Tensor:
            """Manifold mixup at the hidden layer (the residual input is mixed alike)."""
            h = self.pre(x)
            return lam * x + (1 - lam) * x[perm] + self.post(lam * h + (1 - lam) * h[perm])

    return EmbeddingHead()


def cosine_logits(E: Tensor, W: Tensor, temperature: float) -> Tensor:
    """``temperature · cos(E_i, W_k)`` (n, K)."""
    import torch.nn.functional as F

    return temperature * F.normalize(E, dim=-1) @ F.normalize(W, dim=-1).T


def batches(n: int, batch_size: int) -> Iterator[Tensor]:
    """Shuffled index batches of ``range(n)`` from torch's (seeded) global RNG."""
    import torch

    order = torch.randperm(n)
    for start in range(0, n, batch_size):
        yield order[start : start + batch_size]


def count(minimum: int = 1) -> Interval:
    """An integer hyper-parameter >= ``minimum`` (epochs, dimensions, sizes)."""
    return Interval(int, minimum, None, closed="left", text=f"an integer >= {minimum}")


#: positive real hyper-parameters (learning rates, temperatures)
POSITIVE = Interval(float, 0, None, closed="neither")
#: the ACS cluster space's threshold, None for none (SLDA, CEC, FACT)
DISTANCE_THRESHOLD: list[Interval | None] = [
    Interval(float, 0, None, closed="neither", text="> 0 (the distance threshold D)"),
    None,
]


class PrototypeHeadClassifier(IncrementalClassifier):
    """Base of CEC and FACT: head trained in the first session, then class-mean prototypes.

    Subclasses implement ``_train_first_session(torch, Z, y_index)`` (Z: the normalised first
    batch as a float32 tensor; it must set ``self.head_``) and ``_scores(torch, E)`` from the
    embeddings E of the inputs and the prototypes ``self.prototypes``.
    """

    method = ""
    hidden_dim: int
    epochs: int
    batch_size: int
    lr: float
    weight_decay: float
    temperature: float
    random_state: int | None
    distance_threshold: float | None
    head_: EmbeddingHead

    #: the hyper-parameters both methods share (:mod:`fiasco_sim.constraints`); a subclass's
    #: table extends it. A bad value is a one-line error naming the parameter at the first fit.
    _parameter_constraints: ClassVar[ConstraintTable] = {
        "hidden_dim": [count()],
        "epochs": [count()],
        "batch_size": [count()],
        "lr": [POSITIVE],
        "temperature": [POSITIVE],
        "weight_decay": [Interval(float, 0, None, closed="left", text="a finite number >= 0")],
        "distance_threshold": [*DISTANCE_THRESHOLD],
        "random_state": [
            Interval(int, 0, None, closed="left", text="a non-negative int or None"),
            None,
        ],
    }

    def _check_params(self) -> None:
        check_values(self, self._parameter_constraints)

    def _seed(self, *names: str | int) -> int:
        seed = 0 if self.random_state is None else int(self.random_state)
        return int(derive_rng(seed, self.method, *names).integers(2**31))

    def _reset(self) -> None:
        self.sums_ = np.empty((0, self.n_features_in_ if hasattr(self, "n_features_in_") else 0))
        self.counts_ = np.empty(0, dtype=np.int64)
        if self.distance_threshold is not None:
            self.cluster_space_ = ClusterSpace(self.distance_threshold)

    @staticmethod
    def _normalise(X: np.ndarray) -> np.ndarray:
        norms = np.linalg.norm(X, axis=1, keepdims=True)
        return (X / np.maximum(norms, 1e-12)).astype(np.float32)

    def _update(self, X: np.ndarray, y_index: np.ndarray, old_classes: np.ndarray) -> None:
        n_classes = self.classes_.size
        sums = np.zeros((n_classes, X.shape[1]))
        counts = np.zeros(n_classes, dtype=np.int64)
        if old_classes.size:
            where = np.searchsorted(self.classes_, old_classes)
            sums[where] = self.sums_
            counts[where] = self.counts_
        Z = self._normalise(X)
        with torch_session(self._seed("update", self.n_updates_)) as torch:
            Zt = torch.from_numpy(Z)
            if not hasattr(self, "head_"):
                self.n_first_session_classes_ = int(np.unique(y_index).size)
                self._train_first_session(torch, Zt, torch.from_numpy(y_index.astype(np.int64)))
                self.head_.eval()
                for p in self.head_.parameters():
                    p.requires_grad_(False)
            with torch.no_grad():
                E = self.head_(Zt).double().numpy()
        np.add.at(sums, y_index, E)
        np.add.at(counts, y_index, 1)
        self.sums_, self.counts_ = sums, counts
        if self.distance_threshold is not None:
            self.cluster_space_.add(X, self.classes_[y_index])
        self._after_update()

    def _after_update(self) -> None:
        """Hook: recompute what depends on the prototypes (after every update)."""

    @property
    def prototypes(self) -> np.ndarray:
        """Class-mean embeddings (n_classes, d), in the order of ``classes_``."""
        return self.sums_ / self.counts_[:, None]

    def _class_scores(self, X: np.ndarray) -> np.ndarray:
        Z = self._normalise(X)
        with torch_session(self._seed("predict")) as torch, torch.no_grad():
            Zt = torch.from_numpy(Z)
            E = self.head_(Zt)
            return self._scores(torch, E).double().numpy()

    # -- subclass hooks --------------------------------------------------------------------
    def _train_first_session(self, torch: ModuleType, Z: Tensor, y: Tensor) -> None:
        raise NotImplementedError

    def _scores(self, torch: ModuleType, E: Tensor) -> Tensor:
        raise NotImplementedError

    # -- memory ------------------------------------------------------------------------------
    def _torch_nbytes(self, *modules: TorchModule | None) -> int:
        total = 0
        for m in modules:
            if m is None:
                continue
            for t in list(m.parameters()) + list(m.buffers()):
                total += t.numel() * t.element_size()
        return int(total)

    @property
    def model_nbytes(self) -> int:
        """Bytes of the learned model: head (+ method parts), class sums and counts (no data)."""
        if not hasattr(self, "sums_"):
            return 0
        return int(self.sums_.nbytes + self.counts_.nbytes) + self._method_nbytes()

    def _method_nbytes(self) -> int:
        return self._torch_nbytes(self.head_ if hasattr(self, "head_") else None)

    @property
    def nbytes(self) -> int:
        """All bytes held: the model plus the optional ACS cluster space."""
        return self.model_nbytes + (
            self.cluster_space_.nbytes if isinstance(self, HasClusterSpace) else 0
        )


def sgd(torch: ModuleType, params: Iterable[Tensor], lr: float, weight_decay: float) -> Optimizer:
    """SGD with Nesterov momentum 0.9 (the optimiser of both codes' base sessions)."""
    optimiser: Optimizer = torch.optim.SGD(
        params, lr=lr, momentum=0.9, nesterov=True, weight_decay=weight_decay
    )
    return optimiser
