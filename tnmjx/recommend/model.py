"""The edge-flow graph network of GNN-NavCo (SPEC section 8), in plain PyTorch.

An encoder passes messages over the fully connected subgraph of n nodes
(combinations) under one context X; a residual MLP decoder maps each ordered
node pair (with X) to a score, and the predicted objective difference is the
antisymmetric part of that score:

    f_hat(i, j; X) = g(e_i, e_j, X) - g(e_j, e_i, X),

so f_hat(i, j) = -f_hat(j, i) and f_hat(i, i) = 0 hold exactly, for any
weights, in training (the dropout mask of g(i, j) and g(j, i) may differ,
the difference is still antisymmetric) and at inference.  Antisymmetry is
therefore built in rather than encouraged by a loss; what the architecture
does not guarantee is a consistent flow (zero sum around every cycle), which
the cycle loss of :mod:`tnmjx.recommend.train` encourages.

Why plain torch and not PyTorch Geometric: every subgraph is complete and
all subgraphs of a data set have the same size, so the graph is a dense
(B, n, n) batch; mean aggregation over the other nodes is one sum, and the
pair decoder is a broadcast over (B, n, n).  Sparse edge lists and scatter
kernels would add a dependency and be slower on such graphs.

Determinism: parameters are initialised from an explicit ``torch.Generator``
and dropout draws its masks from a generator passed to ``forward``, so a
seed fixes a training run without touching torch's global random state.
"""

from __future__ import annotations

import dataclasses
import math

import torch
from torch import nn

from tnmjx.errors import DesignError


@dataclasses.dataclass(frozen=True)
class ModelConfig:
    """Hyper-parameters of :class:`EdgeFlowNet` (defaults: SPEC section 8).

    Attributes:
        n_features: k, node features per combination (tether-net 7, psig20 10).
        n_context: n_x, continuous variables of the context X (tether-net 17, psig20 10).
        hidden: encoder width (SPEC: 128).
        embed: node-embedding width (SPEC: 64).
        n_layers: message-passing layers (SPEC: 3).
        decoder_layers: linear layers of the residual decoder, input and output included (SPEC: 5).
        decoder_width: width of the decoder.  Not fixed by the SPEC; the decoder runs on all
            n^2 pairs, so its width sets the recommender's latency (100 x 30-node subgraphs, one
            thread, fast path: 64 about 40 ms, 32 about 20 ms, 128 about 2.7x the time of 64; see
            ``benchmarks/results/bench_gnn.json``).
        dropout: dropout probability in encoder and decoder (SPEC: 0.3).
    """

    n_features: int
    n_context: int
    hidden: int = 128
    embed: int = 64
    n_layers: int = 3
    decoder_layers: int = 5
    decoder_width: int = 64
    dropout: float = 0.3

    def __post_init__(self):
        for name in ("n_features", "n_context", "hidden", "embed", "n_layers", "decoder_width"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise DesignError(name, f"invalid value {value!r}", "an integer >= 1")
        if not isinstance(self.decoder_layers, int) or self.decoder_layers < 2:
            raise DesignError("decoder_layers", f"invalid value {self.decoder_layers!r}", "an integer >= 2")
        if not 0.0 <= float(self.dropout) < 1.0:
            raise DesignError("dropout", f"invalid value {self.dropout!r}", "[0, 1)")

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> ModelConfig:
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(d) - names
        if unknown:
            raise DesignError("model config", f"unknown keys {sorted(unknown)}", ", ".join(sorted(names)))
        return cls(**d)


def _linear(n_in: int, n_out: int, generator: torch.Generator | None) -> nn.Linear:
    """nn.Linear with PyTorch's default initialisation drawn from ``generator``."""
    lin = nn.Linear(n_in, n_out)
    with torch.no_grad():
        nn.init.kaiming_uniform_(lin.weight, a=math.sqrt(5), generator=generator)
        bound = 1.0 / math.sqrt(n_in)
        nn.init.uniform_(lin.bias, -bound, bound, generator=generator)
    return lin


def _dropout(h: torch.Tensor, p: float, training: bool, generator: torch.Generator | None) -> torch.Tensor:
    """Inverted dropout whose mask comes from ``generator`` (identity in eval mode or for p = 0)."""
    if not training or p == 0.0:
        return h
    keep = torch.rand(h.shape, generator=generator, dtype=h.dtype) >= p
    return h * keep / (1.0 - p)


class EdgeFlowNet(nn.Module):
    r"""Edge-flow graph network: predicted objective differences on complete subgraphs.

    Encoder (fully connected message passing, mean aggregation as in
    GraphSAGE), with :math:`m_i` the node mask and :math:`x` the context:

    .. math::

        h_i^0 = W_0 [z_i, x] + b_0, \qquad
        \bar h_i^l = \frac{\sum_{j \ne i} m_j h_j^l}{\sum_{j \ne i} m_j},

        h_i^{l+1} = h_i^l + \mathrm{drop}\big(\mathrm{SiLU}(\mathrm{LN}(
            W_s^l h_i^l + W_n^l \bar h_i^l + W_x^l x))\big), \qquad
        e_i = W_e h_i^L.

    Decoder (residual MLP over ordered pairs; the first layer acts on
    :math:`[e_i, e_j, x]` and is evaluated per node, then broadcast):

    .. math::

        d^0_{ij} = \mathrm{SiLU}(A e_i + B e_j + C x + c), \quad
        d^{l+1}_{ij} = d^l_{ij} + \mathrm{drop}(\mathrm{SiLU}(W^l d^l_{ij})), \quad
        g_{ij} = w^\top d_{ij},

        \hat f(i, j; x) = g_{ij} - g_{ji}.

    Shapes:
        - **input:** node features z (B, n, k) normalised, context x (B, n_x) in [0, 1],
          optional node mask (B, n) bool (False = padding / failed evaluation).
        - **output:** f_hat (B, n, n), antisymmetric; rows and columns of masked nodes are 0.
    """

    def __init__(self, config: ModelConfig, generator: torch.Generator | None = None):
        super().__init__()
        c = config
        self.config = c
        self.inp = _linear(c.n_features + c.n_context, c.hidden, generator)
        self.self_lin = nn.ModuleList(_linear(c.hidden, c.hidden, generator) for _ in range(c.n_layers))
        self.nb_lin = nn.ModuleList(_linear(c.hidden, c.hidden, generator) for _ in range(c.n_layers))
        self.ctx_lin = nn.ModuleList(_linear(c.n_context, c.hidden, generator) for _ in range(c.n_layers))
        self.norms = nn.ModuleList(nn.LayerNorm(c.hidden) for _ in range(c.n_layers))
        self.emb = _linear(c.hidden, c.embed, generator)
        self.dec_i = _linear(c.embed, c.decoder_width, generator)
        self.dec_j = nn.Linear(c.embed, c.decoder_width, bias=False)
        self.dec_x = nn.Linear(c.n_context, c.decoder_width, bias=False)
        with torch.no_grad():
            for lin in (self.dec_j, self.dec_x):
                nn.init.kaiming_uniform_(lin.weight, a=math.sqrt(5), generator=generator)
        self.dec_blocks = nn.ModuleList(
            _linear(c.decoder_width, c.decoder_width, generator) for _ in range(c.decoder_layers - 2)
        )
        self.dec_out = _linear(c.decoder_width, 1, generator)

    def encode(
        self, z: torch.Tensor, x: torch.Tensor, mask: torch.Tensor | None = None,
        generator: torch.Generator | None = None,
    ) -> torch.Tensor:
        """Node embeddings e (B, n, embed) from z (B, n, k), x (B, n_x) and mask (B, n)."""
        b, n, _ = z.shape
        m = torch.ones(b, n, 1, dtype=z.dtype) if mask is None else mask.to(z.dtype).unsqueeze(-1)
        p = self.config.dropout
        h = self.inp(torch.cat([z, x.unsqueeze(1).expand(b, n, x.shape[-1])], dim=-1))
        for s_lin, n_lin, x_lin, norm in zip(self.self_lin, self.nb_lin, self.ctx_lin, self.norms, strict=True):
            hm = h * m
            count = (m.sum(dim=1, keepdim=True) - m).clamp_min(1.0)
            mean_others = (hm.sum(dim=1, keepdim=True) - hm) / count
            upd = norm(s_lin(h) + n_lin(mean_others) + x_lin(x).unsqueeze(1))
            h = h + _dropout(nn.functional.silu(upd), p, self.training, generator)
        return self.emb(h)

    def pair_scores(
        self, e: torch.Tensor, x: torch.Tensor, generator: torch.Generator | None = None
    ) -> torch.Tensor:
        """g (B, n, n): the decoder on every ordered pair (i, j) of embeddings e (B, n, embed) under x (B, n_x)."""
        p = self.config.dropout
        d = self.dec_i(e).unsqueeze(2) + self.dec_j(e).unsqueeze(1) + self.dec_x(x)[:, None, None, :]
        d = nn.functional.silu(d)
        for blk in self.dec_blocks:
            d = d + _dropout(nn.functional.silu(blk(d)), p, self.training, generator)
        return self.dec_out(d).squeeze(-1)

    def forward(
        self, z: torch.Tensor, x: torch.Tensor, mask: torch.Tensor | None = None,
        generator: torch.Generator | None = None,
    ) -> torch.Tensor:
        """f_hat (B, n, n), exactly antisymmetric; see the class docstring."""
        self._check_inputs(z, x)
        e = self.encode(z, x, mask, generator)
        g = self.pair_scores(e, x, generator)
        f = g - g.transpose(1, 2)
        if mask is not None:
            mf = mask.to(f.dtype)
            f = f * mf.unsqueeze(2) * mf.unsqueeze(1)
        return f

    def _check_inputs(self, z: torch.Tensor, x: torch.Tensor) -> None:
        if z.ndim != 3 or z.shape[-1] != self.config.n_features:
            raise DesignError("z", f"wrong shape {tuple(z.shape)}", f"(B, n, {self.config.n_features})")
        if x.ndim != 2 or x.shape != (z.shape[0], self.config.n_context):
            raise DesignError("x", f"wrong shape {tuple(x.shape)}", f"({z.shape[0]}, {self.config.n_context})")

    @torch.inference_mode()
    def node_potentials(
        self, z: torch.Tensor, x: torch.Tensor, *, precision: str = "float32", compiled: bool = False,
        pairs_per_chunk: int | None = None,
    ) -> torch.Tensor:
        r"""Least-squares node scores :math:`\Phi_i = \frac1n \sum_j \hat f(i, j)` (B, n); eval mode, no mask.

        The function ``forward`` followed by the row mean computes (what
        :meth:`TrainedModel.node_scores <tnmjx.recommend.checkpoint.TrainedModel.node_scores>`
        returned before), rewritten for speed; with ``precision="float32"`` it equals that
        reference to float32 rounding (about 1e-6 relative):

        - encoder: with :math:`S = \sum_j h_j` the neighbour mean is :math:`(S - h_i)/(n-1)`, so
          :math:`W_s h_i + W_n \bar h_i = (W_s - W_n/(n-1)) h_i + W_n S/(n-1)`: one GEMM per layer on
          the nodes plus one on the (B, hidden) sums; the input layer on :math:`[z, x]` is split
          into a node and a context term (no concatenation);
        - decoder: the first layer on :math:`[e_i, e_j, x]` is evaluated per node
          (:math:`a_i = A e_i + C x + c`, :math:`b_j = B e_j`, the embedding layer folded into A and B)
          and broadcast-added, :math:`d^0_{ij} = \mathrm{SiLU}(a_i + b_j)`; the residual blocks run
          in place on chunks of whole subgraphs (about ``pairs_per_chunk`` pairs) that stay in cache;
        - scores: :math:`\sum_j \hat f(i, j) = \sum_j g_{ij} - \sum_j g_{ji}
          = w^\top (\sum_j d_{ij} - \sum_j d_{ji})`, so the output layer is applied to two
          (B, n, width) sums instead of all n^2 pairs; its bias cancels, and so does the diagonal
          :math:`g_{ii}`, which is in both sums (:math:`\hat f(i, i) = 0`).

        Args:
            z: (B, n, k) normalised node features.
            x: (B, n_x) contexts in [0, 1].
            precision: ``"float32"`` (exact rewrite) or ``"bfloat16"``: the decoder's residual-block
                GEMMs take bfloat16 operands, activations and the residual stream stay float32 (the
                semantics of CPU autocast; not exact: about 2e-3 of the largest score for a trained
                network, and 1 % to 3 % for random networks whose pair terms cancel strongly).
            compiled: run the pair decoder of every full chunk through ``torch.compile`` (inductor,
                C++ on CPU; one compilation per chunk shape and precision, seconds, cached for the
                process; the last, shorter chunk runs eagerly).  Falls back to eager if compilation
                fails.
            pairs_per_chunk: decoder pairs per chunk (default :data:`PAIRS_PER_CHUNK`, or
                :data:`PAIRS_PER_COMPILED_CHUNK` when compiled); at least one subgraph.

        Returns:
            (B, n) float32 scores in the network's unit (lower is better).

        Raises:
            DesignError: wrong shapes, unknown precision, or the network is in training mode
                (dropout is not applied here; use ``forward``).
        """
        if self.training:
            raise DesignError("node_potentials", "called in training mode", "net.eval() first")
        if precision not in _GEMM_DTYPES:
            raise DesignError("precision", f"unknown precision {precision!r}", ", ".join(_GEMM_DTYPES))
        self._check_inputs(z, x)
        c = self.config
        z = z.to(torch.float32).contiguous()
        x = x.to(torch.float32).contiguous()
        b, n, k = z.shape
        if b == 0 or n == 0:
            return torch.zeros(b, n)
        # encoder
        w_in = self.inp.weight
        h = torch.matmul(z, w_in[:, :k].t()).add_(torch.addmm(self.inp.bias, x, w_in[:, k:].t()).unsqueeze(1))
        inv = 1.0 / max(n - 1, 1)
        for s_lin, n_lin, x_lin, norm in zip(self.self_lin, self.nb_lin, self.ctx_lin, self.norms, strict=True):
            w_nb = n_lin.weight * inv
            ctx = torch.addmm(s_lin.bias + n_lin.bias + x_lin.bias, x, x_lin.weight.t())
            ctx = torch.addmm(ctx, h.sum(dim=1), w_nb.t())
            upd = torch.matmul(h, (s_lin.weight - w_nb).t()).add_(ctx.unsqueeze(1))
            upd = nn.functional.layer_norm(upd, norm.normalized_shape, norm.weight, norm.bias, norm.eps)
            h = h.add_(nn.functional.silu(upd, inplace=True))
        # decoder, first layer per node: a_i = A (W_e h_i + b_e) + C x + c, b_j = B (W_e h_j + b_e)
        w = c.decoder_width
        w_ab = torch.cat([self.dec_i.weight, self.dec_j.weight])
        ab = torch.matmul(h, (w_ab @ self.emb.weight).t()).add_(w_ab @ self.emb.bias)
        a = ab[..., :w].add_(torch.addmm(self.dec_i.bias, x, self.dec_x.weight.t()).unsqueeze(1))
        bj = ab[..., w:]
        gd = _GEMM_DTYPES[precision]
        blocks = [(blk.weight.t().to(gd).contiguous(), blk.bias.to(gd)) for blk in self.dec_blocks]
        per_chunk = pairs_per_chunk or (PAIRS_PER_COMPILED_CHUNK if compiled else PAIRS_PER_CHUNK)
        step = min(b, max(1, int(per_chunk) // (n * n)))
        diff = torch.empty(b, n, w)
        fn = _compiled_pair_chunk() if compiled else None
        bufs = None
        for s in range(0, b, step):
            e = min(s + step, b)
            if fn is not None and e - s == step:
                try:
                    diff[s:e] = fn(a[s:e], bj[s:e], *(t for wb in blocks for t in wb))
                    continue
                except Exception as exc:  # inductor needs a working C++ compiler; eager is always correct
                    fn = _compile_failed(exc)
            if bufs is None:
                bufs = _chunk_buffers(step * n * n, w, gd)
            _pair_chunk_eager(a[s:e], bj[s:e], blocks, bufs, diff[s:e])
        return torch.matmul(diff, self.dec_out.weight[0]).mul_(1.0 / n)


#: Decoder pairs per chunk of the eager :meth:`EdgeFlowNet.node_potentials` (3 subgraphs of 30):
#: the (pairs, width) float32 buffers stay in a 2 MB L2 cache; 1,800 to 4,096 were equally fast
#: with one thread, 9,000 was 15 % slower.
PAIRS_PER_CHUNK = 3000
#: Decoder pairs per chunk of the compiled path (10 subgraphs of 30): fewer, larger calls amortise
#: the call overhead (with bfloat16, 9,000 was 10 % faster than 3,600 and 25 % faster than 1,800).
PAIRS_PER_COMPILED_CHUNK = 9000
_GEMM_DTYPES = {"float32": torch.float32, "bfloat16": torch.bfloat16}


def _chunk_buffers(rows: int, w: int, gemm_dtype: torch.dtype) -> tuple[torch.Tensor, ...]:
    """Preallocated (rows, w) buffers: residual stream (float32), block output, GEMM operand (bf16 only)."""
    d = torch.empty(rows, w)
    t = torch.empty(rows, w, dtype=gemm_dtype)
    lo = torch.empty(rows, w, dtype=gemm_dtype) if gemm_dtype != torch.float32 else None
    return d, t, lo


def _pair_chunk_eager(a: torch.Tensor, bj: torch.Tensor, blocks, bufs, out: torch.Tensor) -> None:
    """Eager, in place: out (c, n, w) = sum_j d_ij - sum_j d_ji for the chunk's subgraphs."""
    c, n, w = a.shape
    rows = c * n * n
    d2, t, lo = (None if buf is None else buf[:rows] for buf in bufs)
    d = d2.view(c, n, n, w)
    torch.add(a[:, :, None, :], bj[:, None, :, :], out=d)
    nn.functional.silu(d, inplace=True)
    for wt, bias in blocks:
        if lo is not None:
            lo.copy_(d2)
        torch.addmm(bias, d2 if lo is None else lo, wt, out=t)
        nn.functional.silu(t, inplace=True)
        d2.add_(t)
    torch.sub(d.sum(dim=2), d.sum(dim=1), out=out)


def _pair_chunk(a: torch.Tensor, bj: torch.Tensor, *blocks: torch.Tensor) -> torch.Tensor:
    """Functional form of :func:`_pair_chunk_eager` for ``torch.compile``; blocks = (W_0^T, b_0, W_1^T, ...)."""
    c, n, w = a.shape
    d = nn.functional.silu(a[:, :, None, :] + bj[:, None, :, :]).reshape(c * n * n, w)
    for i in range(0, len(blocks), 2):
        wt, bias = blocks[i], blocks[i + 1]
        d = d + nn.functional.silu(torch.addmm(bias, d.to(wt.dtype), wt))
    d = d.reshape(c, n, n, w)
    return d.sum(dim=2) - d.sum(dim=1)


_COMPILED: dict = {}


def _compiled_pair_chunk():
    """The process-wide compiled :func:`_pair_chunk` (None once compilation has failed).

    Shapes and dtypes are static (``dynamic=False``): torch.compile keeps one compiled graph per
    chunk shape and precision (up to ``torch._dynamo.config.recompile_limit`` of them, 8 by default;
    beyond that dynamo runs the function eagerly).
    """
    if "fn" not in _COMPILED:
        _COMPILED["fn"] = torch.compile(_pair_chunk, dynamic=False)
    return _COMPILED["fn"]


def _compile_failed(exc: Exception) -> None:
    import warnings

    warnings.warn(f"torch.compile of the pair decoder failed ({type(exc).__name__}: {exc}); running eagerly",
                  RuntimeWarning, stacklevel=3)
    _COMPILED["fn"] = None
    return None
