"""Any feature field baked onto lazily filled grids: the same field, read by trilinear interpolation.

While the hand moves, a trial's field is a fixed function of position (the
scene and the trained networks do not change), so it can be sampled once and
read cheaply, as voxel-grid feature fields do. :class:`BakedField` wraps any
:class:`~naf_bench.fields.base.FeatureField` (every built-in kind and a
plugin's alike) and answers a query from the finest of four grids whose
band around the support holds it:

============  ==========================  ===========================================
level         spacing (default)           covers
============  ==========================  ===========================================
finest        2 mm                        cells within 1 cm of a support point
fine          4 mm (the cloud's voxel)    cells within 3 cm of a support point
mid           1 cm                        cells within 12 cm of a support point
coarse        2 cm                        the support's box grown by 60 cm
exact         the wrapped field itself    everything beyond
============  ==========================  ===========================================

A node's feature is computed by the wrapped field the first time a query
needs it (never before, so the cost follows where the hands go: about 50-100
thousand nodes a trial, not the whole band) and kept for the trial. The interpolation is differentiable in the query points (the grid
values are constants), so the optimiser's gradients are those of the
piecewise-trilinear field. World frame, metres, float32.
"""

from __future__ import annotations

import math
import time

import numpy as np
import torch
import torch.nn.functional as F

from naf_bench.fields.base import FeatureField
from naf_bench.fields.config import BakeConfig

LEVEL_NAMES = ("finest", "fine", "mid", "coarse")
"""The grids of a baked field, finest first; queries beyond the coarse grid go to the exact field."""

_CORNERS = torch.tensor([[dx, dy, dz] for dx in (0, 1) for dy in (0, 1) for dz in (0, 1)], dtype=torch.long)
"""The 8 corner offsets of a cell, in node-index units (x slowest, z fastest)."""


class _Store:
    """The baked node features of every level, one row a node, grown geometrically as nodes are baked."""

    def __init__(self, dim: int, device: torch.device):
        self.values = torch.empty(0, dim, dtype=torch.float32, device=device)
        self.rows = 0
        self._gathered = torch.empty(0, dim, dtype=torch.float32, device=device)
        self.gathers = 0
        """Gathers so far: a gather's result is valid while this count has not moved on."""

    def gather(self, rows: torch.Tensor) -> tuple[torch.Tensor, int]:
        """The features (Q, 8, C) of store rows (Q, 8), in a buffer reused from call to call (each step of the
        optimiser would otherwise allocate, and fault in, megabytes), and the gather's number: the buffer holds
        these features until the next gather (:meth:`still_holds`)."""
        n = rows.numel()
        if len(self._gathered) < n:
            self._gathered = self.values.new_empty(n, self.values.shape[1])
        out = self._gathered[:n]
        torch.index_select(self.values, 0, rows.reshape(-1).long(), out=out)
        self.gathers += 1
        return out.view(rows.shape[0], 8, -1), self.gathers

    def still_holds(self, gather: int, rows: torch.Tensor) -> torch.Tensor | None:
        """The corners of gather number ``gather`` of ``rows``, if no gather has replaced them since."""
        if gather != self.gathers:
            return None
        return self._gathered[:rows.numel()].view(rows.shape[0], 8, -1)

    def append(self, features: torch.Tensor) -> torch.Tensor:
        """Store ``features`` (K, C); their rows (K,) int32."""
        start = self.rows
        if start + len(features) > len(self.values):
            grown = self.values.new_empty(max(2 * len(self.values), start + len(features), 1024), self.values.shape[1])
            grown[:start] = self.values[:start]
            self.values = grown
        self.values[start:start + len(features)] = features
        self.rows = start + len(features)
        return torch.arange(start, self.rows, dtype=torch.int32, device=features.device)


class _Grid:
    """One level: a box of ``cells`` (3,) cubic cells of ``spacing`` m from ``origin`` (3,) (world, m), the cells it
    answers (``mask``, None: all), and where each of its nodes' features lies in the shared store."""

    def __init__(self, origin: np.ndarray, spacing: float, cells: np.ndarray, mask: torch.Tensor | None,
                 device: torch.device):
        self.origin = torch.as_tensor(origin, dtype=torch.float32, device=device)
        self.spacing = float(spacing)
        self.cells = torch.as_tensor(cells, dtype=torch.long, device=device)
        self.mask = mask
        nodes = self.cells + 1
        self.strides = torch.stack([nodes[1] * nodes[2], nodes[2], torch.ones_like(nodes[2])])
        self.corner_offsets = (_CORNERS.to(device) * self.strides).sum(1)  # (8,) linear offsets of a cell's corners
        self.slot = torch.full((int(nodes.prod()),), -1, dtype=torch.int32, device=device)
        """Row of each node in the store, -1 while not baked."""
        self.baked = 0
        """Nodes baked so far."""

    def cell_of(self, points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(Q, 3) cell index of each point and (Q,) whether this level answers it."""
        cell = torch.floor((points - self.origin) / self.spacing).long()
        inside = ((cell >= 0) & (cell < self.cells)).all(1)
        if self.mask is not None:
            safe = torch.minimum(cell.clamp_min(0), self.cells - 1)
            inside &= self.mask[safe[:, 0], safe[:, 1], safe[:, 2]]
        return cell, inside

    def node_positions(self, linear: torch.Tensor) -> torch.Tensor:
        """World positions (K, 3) of nodes by linear index (K,)."""
        ix = linear // self.strides[0]
        iy = (linear % self.strides[0]) // self.strides[1]
        iz = linear % self.strides[1]
        return self.origin + self.spacing * torch.stack([ix, iy, iz], 1).to(torch.float32)

    def corner_rows(self, cell: torch.Tensor, store: _Store, evaluate) -> torch.Tensor:
        """Store rows (Q, 8) of the corners of cells ``cell`` (Q, 3), baking missing corners with
        ``evaluate(node positions) -> features`` first."""
        linear = (cell * self.strides).sum(1)[:, None] + self.corner_offsets
        rows = self.slot[linear]
        missing = rows < 0
        if bool(missing.any()):
            new = torch.unique(linear[missing])
            self.slot[new] = store.append(evaluate(self.node_positions(new)))
            self.baked += len(new)
            rows = self.slot[linear]
        return rows


def _corner_weights(t: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Trilinear weights (Q, 8) of a cell's corners (order ``_CORNERS``) at cell positions ``t`` (Q, 3) in [0, 1],
    with the high-node weights t^T (3, Q) and the (y, z) node-pair weights (Q, 4) they are made of. (Written with
    flat (Q,) columns: broadcasting over trailing sizes of 2 is several times slower on the CPU.)"""
    high = t.T.contiguous()
    low = 1.0 - high
    yz = torch.stack([low[1] * low[2], low[1] * high[2], high[1] * low[2], high[1] * high[2]], 1)
    return torch.cat([yz * low[0][:, None], yz * high[0][:, None]], 1), high, yz


class _Lookup(torch.autograd.Function):
    """Trilinear features from the store: forward gathers each point's 8 corner features and blends them;
    backward needs only those corners again (the grid values are constants), a hand-written pass over them. In
    the optimiser's loop no other query comes between a step's forward and backward, so backward reads the
    forward's gather where it is still there (one random-access gather a step, not two)."""

    @staticmethod
    def forward(ctx, points, store, rows, origin, spacing):
        """``points`` (Q, 3); ``rows`` (Q, 8) store rows of their corners; ``origin`` (Q, 3) and ``spacing``
        (Q, 1) of each point's cell (its low corner and edge, m)."""
        weights, high, yz = _corner_weights((points.detach() - origin) / spacing)
        corners, ctx.gather = store.gather(rows)
        out = weights[:, 0:1] * corners[:, 0]
        for k in range(1, 8):
            out.addcmul_(weights[:, k:k + 1], corners[:, k])
        ctx.save_for_backward(high, yz, rows, spacing)
        ctx.store = store
        return out

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, grad):
        high, yz, rows, spacing = ctx.saved_tensors
        corners = ctx.store.still_holds(ctx.gather, rows)
        if corners is None:  # another query came between: gather again (cheaper than keeping (Q, 8, C) per call)
            corners, _ = ctx.store.gather(rows)
        g = torch.bmm(corners, grad[:, :, None])[:, :, 0]  # (Q, 8): dL/d(corner weight), corner k = 4 dx + 2 dy + dz; no (Q, 8, C) temporary
        low = 1.0 - high
        # d(weight)/dt along an axis is the product of the other two axes' weights, signed by the node's end
        d_x = ((g[:, 4:] - g[:, :4]) * yz).sum(1)
        gx = g[:, :4] * low[0][:, None] + g[:, 4:] * high[0][:, None]  # (Q, 4): summed over the x ends, by (dy, dz)
        d_y = (gx[:, 2] - gx[:, 0]) * low[2] + (gx[:, 3] - gx[:, 1]) * high[2]
        d_z = (gx[:, 1] - gx[:, 0]) * low[1] + (gx[:, 3] - gx[:, 2]) * high[1]
        return torch.stack([d_x, d_y, d_z], 1) / spacing, None, None, None, None


def _band_mask(support: torch.Tensor, origin: np.ndarray, spacing: float, cells: np.ndarray, band_m: float) -> torch.Tensor:
    """(cx, cy, cz) bool: the cells within ``band_m`` (per axis, rounded up to whole cells) of a cell holding a
    support point. A separable max filter: three 1-D passes instead of one (2r + 1)^3 one."""
    occupied = torch.zeros(tuple(int(c) for c in cells), dtype=torch.float32, device=support.device)
    cell = torch.floor((support - torch.as_tensor(origin, dtype=torch.float32, device=support.device)) / spacing).long()
    cell = torch.minimum(cell.clamp_min(0), torch.as_tensor(cells, device=support.device) - 1)
    occupied[cell[:, 0], cell[:, 1], cell[:, 2]] = 1.0
    r = int(math.ceil(band_m / spacing))
    grid = occupied[None, None]
    for kernel in ((2 * r + 1, 1, 1), (1, 2 * r + 1, 1), (1, 1, 2 * r + 1)):
        grid = F.max_pool3d(grid, kernel, stride=1, padding=tuple(k // 2 for k in kernel))
    return grid[0, 0] > 0


def _box(lo: np.ndarray, hi: np.ndarray, grow_m: float, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Origin (3,) and whole cells (3,) of a grid of ``spacing`` covering [lo, hi] grown by ``grow_m``."""
    origin = lo - grow_m
    cells = np.maximum(np.ceil((hi + grow_m - origin) / spacing).astype(np.int64), 1)
    return origin, cells


class BakedField(FeatureField):
    """``exact`` read from lazily baked grids (see the module docstring); the same interface as any field.

    ``exact_field`` stays reachable for what must see the field itself (its feature scale, its weights)."""

    def __init__(self, exact: FeatureField, cfg: BakeConfig):
        self.exact_field = exact
        self.cfg = cfg
        self.dim = exact.dim
        self.device = exact.device
        self.support_points = exact.support_points
        support = torch.as_tensor(np.asarray(exact.support_points, dtype=np.float32), device=self.device)
        lo = np.asarray(exact.support_points, dtype=np.float64).min(0)
        hi = np.asarray(exact.support_points, dtype=np.float64).max(0)
        self.store = _Store(self.dim, self.device)
        self.levels: dict[str, _Grid] = {}
        """The grids by name (LEVEL_NAMES order, finest first); a band of 0 leaves its level out."""
        bands = {"finest": (cfg.finest_spacing_m, cfg.finest_band_m), "fine": (cfg.fine_spacing_m, cfg.fine_band_m),
                 "mid": (cfg.mid_spacing_m, cfg.mid_band_m)}
        for name, (spacing, band) in bands.items():
            if band > 0:
                origin, cells = _box(lo, hi, band + spacing, spacing)
                mask = _band_mask(support, origin, spacing, cells, band)
                self.levels[name] = _Grid(origin, spacing, cells, mask, self.device)
        origin, cells = _box(lo, hi, cfg.margin_m, cfg.coarse_spacing_m)
        self.levels["coarse"] = _Grid(origin, cfg.coarse_spacing_m, cells, None, self.device)
        self.bake_s = 0.0
        """Seconds spent computing node features so far."""
        self.queries = {name: 0 for name in (*LEVEL_NAMES, "exact")}
        """Query points answered by each level (and by the exact field) so far."""

    def _evaluate(self, nodes: torch.Tensor) -> torch.Tensor:
        t0 = time.perf_counter()
        with torch.no_grad():
            step = max(1, int(self.cfg.nodes_per_call))
            out = torch.cat([self.exact_field.query(nodes[s:s + step]) for s in range(0, len(nodes), step)])
        self.bake_s += time.perf_counter() - t0
        return out.to(torch.float32)

    def query(self, points: torch.Tensor) -> torch.Tensor:
        with torch.no_grad():  # each point's level (the finest whose cells hold it), its cell and its corners
            q = points.detach()
            rows = torch.empty(len(q), 8, dtype=torch.int32, device=q.device)
            origin = torch.empty_like(q)
            spacing = q.new_empty(len(q), 1)
            left = torch.arange(len(q), device=q.device)  # points no finer level has taken
            for name, grid in self.levels.items():
                cell, mine = grid.cell_of(q if len(left) == len(q) else q[left])
                index, cell = left[mine], cell[mine]
                left = left[~mine]
                self.queries[name] += len(index)
                if len(index):
                    rows[index] = grid.corner_rows(cell, self.store, self._evaluate)
                    origin[index] = grid.origin + grid.spacing * cell.to(q.dtype)
                    spacing[index] = grid.spacing
                if not len(left):
                    break
            if len(left):  # placeholders for the points the exact field answers below
                rows[left], origin[left], spacing[left] = 0, q[left], 1.0
        self.queries["exact"] += len(left)
        if len(left) == len(q):  # nothing on a grid (and the store may still be empty): the exact field alone
            return self.exact_field.query(points)
        out = _Lookup.apply(points, self.store, rows, origin, spacing)
        if len(left):  # beyond the coarse box: the exact field, with its own gradient
            out = out.index_copy(0, left, self.exact_field.query(points[left]))
        return out

    def weights(self, points: torch.Tensor) -> torch.Tensor:
        return self.exact_field.weights(points)

    def stats(self) -> dict:
        """What baking did so far: nodes baked per level, seconds spent baking, query points per level."""
        return {"nodes": {name: grid.baked if grid else 0 for name, grid in ((n, self.levels.get(n)) for n in LEVEL_NAMES)},
                "bake_s": self.bake_s, "queries": dict(self.queries)}


def baked(field: FeatureField, cfg: BakeConfig) -> FeatureField:
    """``field`` baked (``cfg.enabled``), else ``field`` itself."""
    return BakedField(field, cfg) if cfg.enabled else field
