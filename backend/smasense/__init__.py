"""smasense: self-sensing control and contact detection for SMA-driven soft robots."""

__version__ = "0.1.0"
