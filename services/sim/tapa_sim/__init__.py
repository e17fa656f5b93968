"""TaPA simulator: the 120 iTHOR floor plans rendered on the CPU behind an AI2-THOR-shaped API."""
