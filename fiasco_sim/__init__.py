"""fiasco-sim: active class selection for FSCIL on a simulated mobile robot."""

__version__ = "0.1.0"
