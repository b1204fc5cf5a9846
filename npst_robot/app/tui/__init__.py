"""The Textual terminal UI (``npst-robot tui``); the only package that imports Textual."""
