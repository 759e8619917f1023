"""The physics layer: the only modules that own or call a PyBullet client."""
from .world import Sim, SimConfig

__all__ = ["Sim", "SimConfig"]
