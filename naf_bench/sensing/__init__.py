"""Stage 2, sensing: four RGBD cameras render a settled scene; their views are fused into a segmented world-frame cloud."""
