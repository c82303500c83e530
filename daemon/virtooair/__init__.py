"""virtooair: real-time full-body SMPL tracking daemon (sources -> stages -> fusion -> publish)."""
__version__ = "0.1.0"
