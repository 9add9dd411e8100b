"""Feature fields: differentiable maps from query points (B, N, 3) to features (B, N, C).

- :mod:`naf_bench.fields.registry`: ``FIELDS`` (``dff``, ``sparsedff``,
  ``naf``), each a :class:`~naf_bench.fields.base.FieldKind` that pre-trains
  (cached) and builds a :class:`~naf_bench.fields.base.FeatureField`.
- :mod:`naf_bench.fields.idw`: inverse-distance weighting (paper Eq. 2).
- :mod:`naf_bench.fields.naf`: the Neural Attention Field decoder and its
  self-supervised training.

Kept free of imports so that loading the configs stays cheap.
"""
