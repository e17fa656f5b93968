"""TaPA-Bench: judge plans step by step against a scene's ground truth, and report the paper's tables."""
