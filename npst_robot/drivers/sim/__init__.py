"""The simulated arm backend (``sim``): joint-space integration, no hardware."""
