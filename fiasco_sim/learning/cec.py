"""CEC (Zhang et al., CVPR 2021, "Few-Shot Incremental Learning with Continually Evolved
Classifiers").

Re-implemented on frozen features after ``icoz69/CEC-CVPR2021`` (``models/base`` pre-training,
``models/cec``):

1. first session, pre-training: the MLP embedding head with a cosine classifier
   (temperature 16) by cross-entropy, SGD (Nesterov momentum 0.9, weight decay 5e-4,
   cosine-annealed lr 0.1); then the head is frozen and every class is represented by its
   class-mean embedding (``replace_base_fc``);
2. first session, the *continually evolved classifier*: a graph attention model (one-head
   self-attention with residual + LayerNorm, CEC's ``MultiHeadAttention``; output dropout
   ``dropout``, CEC 0.5, here 0 by default, see below)
   over the set {all prototypes} ∪ {the query}; the query and the adapted prototypes are
   compared by ``temperature · cos``. It is trained by pseudo-incremental episodes sampled
   from the first session's embedded data: ``episode_way`` classes, ``episode_shot`` support
   vectors per class form the prototypes (CEC: 1), up to ``episode_query`` other vectors per
   class are the queries (CEC: 10), cross-entropy over the episode's classes;
3. later sessions add class-mean prototypes; every prediction adapts the whole prototype set
   with the graph model (CEC's ``test``: fc weights ∪ query through ``slf_attn``).

Deviations forced by frozen features: CEC makes its pseudo-novel half of each episode by
rotating images by 90/180/270° (``low_way`` classes); rotations do not exist for feature
vectors, so an episode's classes are all real first-session classes (``episode_way`` of them,
default 15 + 15 → all of the first session's when it has fewer). The attention-weight dropout
(0.1) is left out: the (P + 1)-node attention is computed through an exact factorisation
(see :func:`adapted_logits`). The output dropout defaults to 0 instead of CEC's 0.5: with it
training must build an (n, P, d) tensor per episode; measured on the procedural pure-FSCIL
benchmark (seeds 0–2, ``fscil`` protocol) 0 and 0.5 give 74.42 vs 74.45 % average incremental
accuracy at 1.4 vs 3.8 CPU s for the first session.

Hyper-parameters (source): temperature 16, episode_shot 1, episode_query 10, episode_way 30
(15 + 15 low_way), SGD momentum 0.9 / weight decay 5e-4 (CEC ``train.py`` / README). CEC trains
100 epochs × 50 episodes (5,000) with lrg 0.0002 on a GPU; here ``episodes`` = 300 with
``graph_lr`` 0.01 (scaled to CPU: ~17× fewer steps, larger steps). Head pre-training: 100
epochs (CEC pre-trains 100 epochs of a whole CNN; a small head converges in fewer).

State: the head, the attention model (4·e² + 3e parameters), per-class embedding sums and
counts. No training vectors (the first session's embeddings only during its ``partial_fit``).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, ClassVar, Protocol

import numpy as np

from fiasco_sim.constraints import ConstraintTable, Interval
from fiasco_sim.learning.prototypes import (
    POSITIVE,
    PrototypeHeadClassifier,
    TorchModule,
    batches,
    cosine_logits,
    count,
    make_head,
    sgd,
)

if TYPE_CHECKING:
    from types import ModuleType

    from torch import Tensor, nn

QUERY_CHUNK = 64  # queries adapted at once at inference (chunk × prototypes × d floats)


class GraphAttentionModule(TorchModule, Protocol):
    """The graph attention model of :func:`make_attention` (a torch ``nn.Module``)."""

    w_q: nn.Linear
    w_k: nn.Linear
    w_v: nn.Linear
    fc: nn.Linear
    norm: nn.LayerNorm
    dropout: nn.Dropout


def make_attention(dim: int, attention_dim: int, dropout: float) -> GraphAttentionModule:
    """CEC's one-head ``MultiHeadAttention(1, d, d_k, d_v)`` with d_k = d_v = ``attention_dim``:
    W_q, W_k, W_v (d → d_k, no bias), fc (d_v → d), LayerNorm(d)."""
    from torch import nn

    class GraphAttention(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.w_q = nn.Linear(dim, attention_dim, bias=False)
            self.w_k = nn.Linear(dim, attention_dim, bias=False)
            self.w_v = nn.Linear(dim, attention_dim, bias=False)
            std = math.sqrt(2.0 / (dim + attention_dim))
            for lin in (self.w_q, self.w_k, self.w_v):
                nn.init.normal_(lin.weight, mean=0.0, std=std)
            self.fc = nn.Linear(attention_dim, dim)
            nn.init.xavier_normal_(self.fc.weight)
            self.norm = nn.LayerNorm(dim)
            self.dropout = nn.Dropout(dropout)

    return GraphAttention()


def adapted_logits(
    torch: ModuleType,
    attn: GraphAttentionModule,
    protos: Tensor,
    queries: Tensor,
    temperature: float,
) -> Tensor:
    """``temperature · cos(query', proto'_k)`` (n, P) after self-attention over {P prototypes,
    query}.

    For each query the graph has P + 1 nodes. Node i's attention output is a softmax-weighted
    mean of the value vectors; split into the P prototype keys and the query key it is
    ``λ_i ū_i + (1 − λ_i) v_q`` with ``ū_i`` the softmax mean over the prototypes alone (the
    same for every query), ``λ_i = σ(logsumexp_j a_ij − a_iq)``. The fc layer is linear, so
    only λ depends on the query: the cost is O(n·P·d) instead of O(n·P²·d). In eval mode the
    LayerNorm and the cosine are computed from dot products too (:func:`_eval_logits`), so
    no (n, P, d) tensor is built; training (dropout) builds it chunk by chunk.
    """
    F = torch.nn.functional
    scale = 1.0 / math.sqrt(attn.w_q.out_features)
    Qp, Kp, Vp = attn.w_q(protos), attn.w_k(protos), attn.w_v(protos)
    a_pp = (Qp @ Kp.T) * scale  # (P, P)
    lse_p = torch.logsumexp(a_pp, dim=1)  # (P,)
    U = F.softmax(a_pp, dim=1) @ Vp  # (P, d): ū_i
    FU = U @ attn.fc.weight.T  # fc(ū) without bias
    if not attn.training or attn.dropout.p == 0.0:
        return _eval_logits(torch, attn, protos, queries, temperature, Qp, Kp, Vp, lse_p, FU, scale)
    out = []
    for start in range(0, queries.shape[0], QUERY_CHUNK):
        q = queries[start : start + QUERY_CHUNK]
        qq, kq, vq = attn.w_q(q), attn.w_k(q), attn.w_v(q)
        a_pq = (kq @ Qp.T) * scale  # (c, P): prototype i attending to the query
        lam = torch.sigmoid(lse_p[None, :] - a_pq)[..., None]  # (c, P, 1)
        Fv = vq @ attn.fc.weight.T  # (c, d)
        h = lam * FU[None] + (1 - lam) * Fv[:, None, :] + attn.fc.bias
        h = attn.norm(attn.dropout(h) + protos[None])  # (c, P, d): adapted prototypes
        # the query attends to all P + 1 nodes
        a_q = torch.cat([(qq @ Kp.T) * scale, (qq * kq).sum(1, keepdim=True) * scale], dim=1)
        w = F.softmax(a_q, dim=1)
        oq = w[:, :-1] @ Vp + w[:, -1:] * vq
        hq = attn.norm(attn.dropout(attn.fc(oq)) + q)  # (c, d)
        out.append(temperature * F.cosine_similarity(hq[:, None, :], h, dim=-1))
    return torch.cat(out, dim=0)


def _query_side(
    torch: ModuleType,
    attn: GraphAttentionModule,
    q: Tensor,
    Qp: Tensor,
    Kp: Tensor,
    Vp: Tensor,
    scale: float,
) -> tuple[Tensor, Tensor, Tensor]:
    """For queries q: λ-logits a_pq (c, P), fc(v_q) (c, d) and the adapted query (c, d)."""
    F = torch.nn.functional
    qq, kq, vq = attn.w_q(q), attn.w_k(q), attn.w_v(q)
    a_pq = (kq @ Qp.T) * scale
    Fv = vq @ attn.fc.weight.T
    a_q = torch.cat([(qq @ Kp.T) * scale, (qq * kq).sum(1, keepdim=True) * scale], dim=1)
    w = F.softmax(a_q, dim=1)
    hq = attn.norm(attn.fc(w[:, :-1] @ Vp + w[:, -1:] * vq) + q)
    return a_pq, Fv, hq


def _eval_logits(
    torch: ModuleType,
    attn: GraphAttentionModule,
    protos: Tensor,
    queries: Tensor,
    temperature: float,
    Qp: Tensor,
    Kp: Tensor,
    Vp: Tensor,
    lse_p: Tensor,
    FU: Tensor,
    scale: float,
) -> Tensor:
    """Logits without dropout and without the (n, P, d) tensor: LayerNorm and cosine from dot
    products.

    The pre-norm adapted prototype is ``h = α_i − μ β_i + μ v`` with α_i = p_i + b + fc(ū_i),
    β_i = fc(ū_i), v = fc(v_q), μ = 1 − λ. Its mean, variance, γ-weighted dot product with the
    adapted query and γ-weighted norm are sums of (n × P) matrix products of centred parts.
    """
    g, beta_ln, eps = attn.norm.weight, attn.norm.bias, attn.norm.eps
    d = protos.shape[1]
    alpha = protos + attn.fc.bias + FU
    A = alpha - alpha.mean(1, keepdim=True)  # centred α (P, d)
    B = FU - FU.mean(1, keepdim=True)  # centred β (P, d)
    g2 = g * g
    AA, BB, AB = (A * A * g2).sum(1), (B * B * g2).sum(1), (A * B * g2).sum(1)  # γ²-weighted (P,)
    A2, B2, ABu = (A * A).sum(1), (B * B).sum(1), (A * B).sum(1)  # unweighted (P,)
    gb = g * beta_ln
    Agb, Bgb = A @ gb, B @ gb  # (P,)
    out = []
    for start in range(0, queries.shape[0], QUERY_CHUNK):
        q = queries[start : start + QUERY_CHUNK]
        a_pq, Fv, hq = _query_side(torch, attn, q, Qp, Kp, Vp, scale)
        mu = 1 - torch.sigmoid(lse_p[None, :] - a_pq)  # (c, P)
        V = Fv - Fv.mean(1, keepdim=True)  # centred v (c, d)
        # variance of h over d (population, as LayerNorm)
        var = (
            A2[None]
            + mu**2 * (B2[None] + (V * V).sum(1, keepdim=True))
            - 2 * mu * ABu[None]
            + 2 * mu * (V @ A.T)
            - 2 * mu**2 * (V @ B.T)
        ) / d
        inv = 1.0 / torch.sqrt(var.clamp_min(0) + eps)
        gq = hq * g  # (c, d)
        dot = (
            inv * (gq @ A.T - mu * (gq @ B.T) + mu * (gq * V).sum(1, keepdim=True))
            + (hq @ beta_ln)[:, None]
        )
        Vg2 = V * g2
        wsq = (
            AA[None]
            + mu**2 * (BB[None] + (V * Vg2).sum(1, keepdim=True))
            - 2 * mu * AB[None]
            + 2 * mu * (Vg2 @ A.T)
            - 2 * mu**2 * (Vg2 @ B.T)
        )
        lin = Agb[None] - mu * Bgb[None] + mu * (V @ gb)[:, None]
        norm2 = inv**2 * wsq + 2 * inv * lin + (beta_ln @ beta_ln)
        cos = dot / (
            torch.sqrt(norm2.clamp_min(1e-16)) * hq.norm(dim=1, keepdim=True).clamp_min(1e-8)
        )
        out.append(temperature * cos)
    return torch.cat(out, dim=0)


class CECClassifier(PrototypeHeadClassifier):
    """CEC: frozen pre-trained head + class-mean prototypes adapted by a graph attention model."""

    method = "cec"

    def __init__(
        self,
        hidden_dim: int = 256,
        epochs: int = 50,
        batch_size: int = 128,
        lr: float = 0.1,
        weight_decay: float = 5e-4,
        temperature: float = 16.0,
        attention_dim: int = 128,
        episodes: int = 100,
        episode_way: int = 30,
        episode_shot: int = 1,
        episode_query: int = 10,
        graph_lr: float = 0.01,
        dropout: float = 0.0,
        random_state: int | None = None,
        distance_threshold: float | None = None,
    ) -> None:
        self.hidden_dim = hidden_dim
        self.epochs = epochs
        self.batch_size = batch_size
        self.lr = lr
        self.weight_decay = weight_decay
        self.temperature = temperature
        self.attention_dim = attention_dim
        self.episodes = episodes
        self.episode_way = episode_way
        self.episode_shot = episode_shot
        self.episode_query = episode_query
        self.graph_lr = graph_lr
        self.dropout = dropout
        self.random_state = random_state
        self.distance_threshold = distance_threshold

    #: the shared table plus CEC's graph-model parameters (checked at every fit)
    _parameter_constraints: ClassVar[ConstraintTable] = {
        **PrototypeHeadClassifier._parameter_constraints,
        "attention_dim": [count()],
        "episodes": [count(0)],
        "episode_way": [count(2)],
        "episode_shot": [count()],
        "episode_query": [count()],
        "graph_lr": [POSITIVE],
        "dropout": [Interval(float, 0, 1, closed="left")],
    }
    attention_: GraphAttentionModule

    def _train_first_session(self, torch: ModuleType, Z: Tensor, y: Tensor) -> None:
        F = torch.nn.functional
        n_base = int(y.max()) + 1
        e = int(Z.shape[1])
        T = float(self.temperature)
        # 1. pre-training: head + cosine classifier
        self.head_ = make_head(Z.shape[1], int(self.hidden_dim))
        fc = torch.nn.Parameter(torch.empty(n_base, e))
        torch.nn.init.kaiming_uniform_(fc, a=math.sqrt(5))
        opt = sgd(torch, [*self.head_.parameters(), fc], float(self.lr), float(self.weight_decay))
        epochs = int(self.epochs)
        sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=epochs)
        self.head_.train()
        for _ in range(epochs):
            for idx in batches(Z.shape[0], int(self.batch_size)):
                loss = F.cross_entropy(cosine_logits(self.head_(Z[idx]), fc, T), y[idx])
                opt.zero_grad()
                loss.backward()
                opt.step()
            sched.step()
        self.head_.eval()
        for p in self.head_.parameters():
            p.requires_grad_(False)
        # 2. graph attention by pseudo-incremental episodes on the frozen embeddings
        self.attention_ = make_attention(e, int(self.attention_dim), float(self.dropout))
        with torch.no_grad():
            E = self.head_(Z)
        self.n_episodes_trained_ = self._train_graph(torch, E, y, n_base)
        self.attention_.eval()
        for p in self.attention_.parameters():
            p.requires_grad_(False)

    def _train_graph(self, torch: ModuleType, E: Tensor, y: Tensor, n_base: int) -> int:
        """Pseudo-incremental episodes; returns how many were trained (0: too few examples)."""
        F = torch.nn.functional
        shot, n_query = int(self.episode_shot), int(self.episode_query)
        pools = [torch.nonzero(y == c).flatten() for c in range(n_base)]
        usable = [c for c in range(n_base) if pools[c].numel() >= shot]
        if len(usable) < 2 or not any(pools[c].numel() > shot for c in usable):
            return 0  # no episode has a query: the graph model stays as initialised, unused
        opt = sgd(
            torch,
            list(self.attention_.parameters()),
            float(self.graph_lr),
            float(self.weight_decay),
        )
        self.attention_.train()
        way = min(int(self.episode_way), len(usable))
        usable_t = torch.tensor(usable)
        trained = 0
        for _ in range(int(self.episodes)):
            classes = usable_t[torch.randperm(len(usable))[:way]]
            protos, queries, labels = [], [], []
            for j, c in enumerate(classes.tolist()):
                pool = pools[c][torch.randperm(pools[c].numel())]
                protos.append(E[pool[:shot]].mean(0))
                q = pool[shot : shot + n_query]
                queries.append(E[q])
                labels.append(torch.full((q.numel(),), j, dtype=torch.long))
            Q = torch.cat(queries)
            if Q.shape[0] == 0:
                continue
            logits = adapted_logits(
                torch, self.attention_, torch.stack(protos), Q, float(self.temperature)
            )
            loss = F.cross_entropy(logits, torch.cat(labels))
            opt.zero_grad()
            loss.backward()
            opt.step()
            trained += 1
        return trained

    def _scores(self, torch: ModuleType, E: Tensor) -> Tensor:
        protos = torch.from_numpy(self.prototypes.astype(np.float32))
        if self.n_episodes_trained_ == 0:
            return cosine_logits(E, protos, float(self.temperature))
        return adapted_logits(torch, self.attention_, protos, E, float(self.temperature))

    def _method_nbytes(self) -> int:
        attention = self.attention_ if hasattr(self, "attention_") else None
        return super()._method_nbytes() + self._torch_nbytes(attention)
