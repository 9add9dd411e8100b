"""Per-pixel features from a 2D backbone, and their transfer onto the scene cloud.

- :mod:`naf_bench.features.backbones`: the ``BACKBONES`` registry
  (``synthetic``, ``dinov2``) and the :class:`FeatureMap` they return.
- :mod:`naf_bench.features.backproject`: pixel features gathered at the cloud's
  points, in their own view or averaged over every view that sees them.
- :mod:`naf_bench.features.sparsedff`: SparseDFF's cross-view pruning and its
  feature-refinement MLP.

Kept free of imports so that loading the configs stays cheap.
"""
