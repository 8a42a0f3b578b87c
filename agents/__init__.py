"""Controllers and evaluation for TruckRoll."""
