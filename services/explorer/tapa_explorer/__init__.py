"""TaPA explorer: where the agent stands and looks, who detects each view, and what the scene holds."""
