"""Application layer: CLI, recorder, demonstrators, embodied env, HIL checks, TUI."""
