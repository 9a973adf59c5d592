"""ACPPO trainer package (placeholder until the trainer issue lands)."""

__version__ = "0.0.1"
