"""Objects: procedural meshes with semantic part labels and convex collision pieces.

- :mod:`~naf_bench.objects.parts`: the shared part vocabulary (ids stored in assets and records).
- :mod:`~naf_bench.objects.shapes`: labelled convex solids (ellipsoids, round cones, rounded boxes, cylinders).
- :mod:`~naf_bench.objects.build`: union (manifold3d), per-face labels, re-centring, CoACD pieces.
- :mod:`~naf_bench.objects.animals`, :mod:`~naf_bench.objects.tools`, :mod:`~naf_bench.objects.distractors`:
  the generators, registered in :data:`~naf_bench.objects.generator.CATEGORIES`.
- :mod:`~naf_bench.objects.library`: the committed assets (``naf-bench make-assets``) and
  :func:`~naf_bench.objects.library.load_object`, :func:`~naf_bench.objects.library.labelled_mesh`.
- :mod:`~naf_bench.objects.gallery`: pictures with every part in its vocabulary colour.
"""
