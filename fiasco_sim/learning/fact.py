"""FACT (Zhou et al., CVPR 2022, "Forward Compatible Few-Shot Class-Incremental Learning") on frozen
features.

First session (``zhoudw-zdw/CVPR22-Fact`` ``models/fact``, re-implemented on an MLP head):

* a cosine classifier (temperature 16) with one learnable prototype per first-session class
  plus ``n_virtual`` learnable *virtual* prototypes (orthogonal init), all trained with the
  head by SGD (Nesterov momentum 0.9, weight decay 5e-4, cosine-annealed lr);
* loss = CE over the real classes + ``balance`` × (L2 + L3 + L4):
  L2 — with the true class masked out, each example is pushed to the virtual class (among the
  3 assigned at random to its class, FACT's ``masknum``) it already scores highest;
  L3/L4 — manifold mixup (β ~ Beta(α, α)) of the hidden layer between examples of different
  classes: the mix must fall in a virtual class (argmax over virtual prototypes), and with that
  one masked out, in its nearest real class;
* then the real prototypes are replaced by class-mean embeddings (``replace_base_fc``).

Later sessions keep the head fixed and add class-mean prototypes (``update_fc_avg``).
Inference is FACT's ``test_intergrate``: ``(1 − η) softmax(T cos(e, prototypes)) +
η softmax(top-k(cos(e, virtual)) · cos(virtual, prototypes))`` with η = 0.1, k = 40.

Hyper-parameters (source): temperature 16, SGD momentum 0.9 / weight decay 5e-4, α = 0.5,
masknum 3, η = 0.1, k = 40 — the paper's CIFAR/miniImageNet scripts; balance 0.01 — its
CUB / miniImageNet scripts (ImageNet-pretrained backbones, like ours); lr 0.1 — its CIFAR /
mini base lr (the head is trained from scratch); epochs 100 (the code trains 400–1000 epochs of
a whole CNN; 100 full passes of a small head converge on ≤ a few thousand vectors — scaled
to CPU); ``n_virtual`` 40 (CIFAR: 100 − 60 base classes; the episode does not know how many
classes will come, so this is a fixed budget). Deviations: virtual classes are chosen by
argmax over the *assigned* virtual prototypes (the code multiplies logits by the 0/1 mask,
which can pick an unassigned one when all assigned logits are negative); the projection
matrix normalises each prototype (the code normalises the transposed matrix per feature).

State after the first session: head, the normalised virtual prototypes (n_virtual × d),
per-class embedding sums and counts. No training vectors.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

import numpy as np

from fiasco_sim.constraints import ConstraintTable, Interval
from fiasco_sim.learning.prototypes import (
    POSITIVE,
    PrototypeHeadClassifier,
    batches,
    cosine_logits,
    count,
    make_head,
    sgd,
)

if TYPE_CHECKING:
    from types import ModuleType

    from torch import Tensor

MASKNUM = 3  # virtual classes assigned to each real class for L2 (FACT's fscil_trainer)


class FACTClassifier(PrototypeHeadClassifier):
    """FACT: forward-compatible training with virtual prototypes, then a class-mean cosine
    classifier."""

    method = "fact"

    def __init__(
        self,
        hidden_dim: int = 256,
        n_virtual: int = 40,
        epochs: int = 50,
        batch_size: int = 128,
        lr: float = 0.1,
        weight_decay: float = 5e-4,
        temperature: float = 16.0,
        balance: float = 0.01,
        alpha: float = 0.5,
        eta: float = 0.1,
        top_k: int = 40,
        random_state: int | None = None,
        distance_threshold: float | None = None,
    ) -> None:
        self.hidden_dim = hidden_dim
        self.n_virtual = n_virtual
        self.epochs = epochs
        self.batch_size = batch_size
        self.lr = lr
        self.weight_decay = weight_decay
        self.temperature = temperature
        self.balance = balance
        self.alpha = alpha
        self.eta = eta
        self.top_k = top_k
        self.random_state = random_state
        self.distance_threshold = distance_threshold

    #: the shared table plus FACT's virtual-class parameters (checked at every fit)
    _parameter_constraints: ClassVar[ConstraintTable] = {
        **PrototypeHeadClassifier._parameter_constraints,
        "n_virtual": [count()],
        "top_k": [count()],
        "alpha": [POSITIVE],
        "eta": [Interval(float, 0, 1)],
        "balance": [Interval(float, 0, None, closed="left")],
    }
    virtual_: Tensor

    def _train_first_session(self, torch: ModuleType, Z: Tensor, y: Tensor) -> None:
        F = torch.nn.functional
        n_base = int(y.max()) + 1
        V = int(self.n_virtual)
        self.head_ = make_head(Z.shape[1], int(self.hidden_dim))
        fc = torch.nn.Parameter(torch.empty(n_base + V, int(Z.shape[1])))
        torch.nn.init.orthogonal_(fc)
        # virtual classes each assigned to MASKNUM random real classes (FACT's ``mask``)
        mask = torch.zeros(n_base, n_base + V, dtype=torch.bool)
        for v in range(V):
            picked = torch.randperm(n_base)[: min(MASKNUM, n_base)]
            mask[picked, n_base + v] = True
        empty = ~mask[:, n_base:].any(1)
        mask[empty, n_base:] = True  # a class no virtual class picked may use any of them
        opt = sgd(torch, [*self.head_.parameters(), fc], float(self.lr), float(self.weight_decay))
        epochs = int(self.epochs)
        sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=epochs)
        beta_dist = torch.distributions.Beta(float(self.alpha), float(self.alpha))
        T, balance = float(self.temperature), float(self.balance)
        self.head_.train()
        for _ in range(epochs):
            for idx in batches(Z.shape[0], int(self.batch_size)):
                x, lab = Z[idx], y[idx]
                logits = cosine_logits(self.head_(x), fc, T)
                loss = F.cross_entropy(logits[:, :n_base], lab)
                if balance > 0:
                    true = F.one_hot(lab, n_base + V).bool()
                    masked = logits.masked_fill(true, -1e9)
                    chosen = masked.masked_fill(~mask[lab], -1e9)
                    pseudo = torch.argmax(chosen[:, n_base:], dim=-1) + n_base
                    loss2 = F.cross_entropy(masked, pseudo)
                    lam = float(beta_dist.sample())
                    perm = torch.randperm(x.shape[0])
                    mixed = cosine_logits(self.head_.mixed(x, perm, lam), fc, T)
                    mixed = mixed[lab[perm] != lab]
                    if mixed.shape[0]:
                        new = torch.argmax(mixed[:, n_base:], dim=-1) + n_base
                        old = torch.argmax(mixed[:, :n_base], dim=-1)
                        loss3 = F.cross_entropy(mixed, new)
                        loss4 = F.cross_entropy(
                            mixed.masked_fill(F.one_hot(new, n_base + V).bool(), -1e9), old
                        )
                    else:
                        loss3 = loss4 = torch.zeros(())
                    loss = loss + balance * (loss2 + loss3 + loss4)
                opt.zero_grad()
                loss.backward()
                opt.step()
            sched.step()
        self.virtual_ = F.normalize(fc.detach()[n_base:], dim=-1).clone()

    def _scores(self, torch: ModuleType, E: Tensor) -> Tensor:
        F = torch.nn.functional
        protos = torch.from_numpy(self.prototypes.astype(np.float32))
        logits2 = cosine_logits(E, protos, float(self.temperature))
        eta = float(self.eta)
        if eta == 0.0:
            return F.softmax(logits2, dim=1)
        proj_matrix = self.virtual_ @ F.normalize(protos, dim=-1).T  # (V, K)
        proj = F.normalize(E, dim=-1) @ self.virtual_.T  # (n, V)
        k = min(int(self.top_k), proj.shape[1])
        top, indices = torch.topk(proj, k, dim=1)
        sparse = torch.zeros_like(proj).scatter(1, indices, top)
        logits1 = sparse @ proj_matrix
        return eta * F.softmax(logits1, dim=1) + (1 - eta) * F.softmax(logits2, dim=1)

    def _method_nbytes(self) -> int:
        v = self.virtual_ if hasattr(self, "virtual_") else None
        return super()._method_nbytes() + (
            int(v.numel() * v.element_size()) if v is not None else 0
        )
