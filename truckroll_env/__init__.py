"""TruckRoll: learning-based active anti-roll control of heavy trucks."""

__version__ = "0.1.0"
