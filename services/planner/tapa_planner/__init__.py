"""TaPA planner: grounded task plans from llama.cpp on the CPU."""
