"""Grounded plan tuning for TaPA: object lists, (instruction, plan) datasets, LoRA tuning, GGUF export."""
