"""hoic: physically plausible hand-object interaction from noisy kinematic tracking."""

__version__ = "0.1.0"
