"""v2f: explainable multi-objective reinforcement learning (V2f-MORL) from the command line."""

__version__ = "0.1.0"
