"""Pictures and video of runs (headless TinyRenderer; overlays with OpenCV)."""
