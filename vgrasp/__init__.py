"""vgrasp — physics-based virtual-hand grasping for VR (Leap Motion hands in PyBullet)."""
__version__ = "0.1.0"
