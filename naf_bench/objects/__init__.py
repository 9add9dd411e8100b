"""Objects: procedural meshes with semantic part labels and convex collision pieces."""
