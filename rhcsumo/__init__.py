"""rhcsumo: receding-horizon-control taxi dispatch (Miao et al.) co-simulated with SUMO."""

__version__ = "0.1.0"
