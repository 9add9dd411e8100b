"""Feature fields: differentiable maps from query points (B, N, 3) to features (B, N, C).

- :mod:`naf_bench.fields.registry`: ``FIELDS`` (``dff``, ``sparsedff``,
  ``naf``, and the controls ``dff_sharp`` and ``naf_idw_residual``), each a
  :class:`~naf_bench.fields.base.FieldKind` that pre-trains (cached) and
  builds a :class:`~naf_bench.fields.base.FeatureField`.
- :mod:`naf_bench.fields.idw`: inverse-distance weighting (paper Eq. 2).
- :mod:`naf_bench.fields.naf`: the Neural Attention Field decoder (the paper's
  attention over the scene points) and its self-supervised training.
- :mod:`naf_bench.fields.dff_sharp`, :mod:`naf_bench.fields.naf_idw_residual`:
  controls that tell NAF's attention from a sharpened IDW (docs/naf.md).

Kept free of imports so that loading the configs stays cheap.
"""
