"""The lift test: a grasp executed by the arm and hand in physics, measured and judged (DESIGN.md section 4)."""
