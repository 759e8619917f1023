"""Frame sinks: an MP4 video (OpenCV ``VideoWriter``, mp4v) or a folder of numbered PNGs.

:func:`open_sink` picks by the output path: a ``.mp4`` / ``.avi`` file becomes a video, anything
else a folder of ``frame_00000.png`` … . The video is opened on the first frame (its size fixes
the video's size); every later frame must have that size.
"""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

#: Video containers by suffix and the FourCC written into each. mp4v (MPEG-4 part 2) is the codec
#: opencv-python(-headless) wheels can always write (they ship no H.264 encoder).
VIDEO_CODECS = {".mp4": "mp4v", ".avi": "MJPG"}
#: PNG file names inside a frame folder.
PNG_PATTERN = "frame_{:05d}.png"


class VideoSink:
    """Write RGB frames ``(H, W, 3)`` uint8 to a video file at ``fps`` frames per second."""

    def __init__(self, path, fps: float):
        self.path = Path(path)
        if self.path.suffix.lower() not in VIDEO_CODECS:
            raise ValueError(f"video file must end in one of {sorted(VIDEO_CODECS)}, got {self.path.name}")
        if not (np.isfinite(fps) and 0 < fps <= 1000):
            raise ValueError(f"fps must be in (0, 1000], got {fps}")
        self.fps = float(fps)
        self.frames = 0
        self.size: tuple[int, int] | None = None
        self._writer = None

    def write(self, image_rgb: np.ndarray) -> None:
        img = _check(image_rgb)
        h, w = img.shape[:2]
        if self._writer is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            fourcc = cv2.VideoWriter_fourcc(*VIDEO_CODECS[self.path.suffix.lower()])
            self._writer = cv2.VideoWriter(str(self.path), fourcc, self.fps, (w, h))
            if not self._writer.isOpened():
                raise OSError(f"OpenCV could not open {self.path} for writing")
            self.size = (w, h)
        elif (w, h) != self.size:
            raise ValueError(f"frame {self.frames} is {w}x{h}, the video is {self.size[0]}x{self.size[1]}")
        self._writer.write(cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
        self.frames += 1

    def close(self) -> None:
        if self._writer is not None:
            self._writer.release()
            self._writer = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class PngSink:
    """Write RGB frames as numbered PNGs into a folder."""

    def __init__(self, folder):
        self.path = Path(folder)
        if self.path.exists() and not self.path.is_dir():
            raise ValueError(f"{self.path} exists and is not a folder")
        self.frames = 0
        self.size: tuple[int, int] | None = None

    def write(self, image_rgb: np.ndarray) -> None:
        img = _check(image_rgb)
        self.path.mkdir(parents=True, exist_ok=True)
        p = self.path / PNG_PATTERN.format(self.frames)
        if not cv2.imwrite(str(p), cv2.cvtColor(img, cv2.COLOR_RGB2BGR)):
            raise OSError(f"could not write {p}")
        self.size = (img.shape[1], img.shape[0])
        self.frames += 1

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _check(image_rgb) -> np.ndarray:
    img = np.asarray(image_rgb)
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise ValueError(f"frames must be (H, W, 3) uint8 RGB, got {img.shape} {img.dtype}")
    return np.ascontiguousarray(img)


def is_video_path(path) -> bool:
    return Path(path).suffix.lower() in VIDEO_CODECS


def open_sink(out, fps: float):
    """A :class:`VideoSink` for ``*.mp4`` / ``*.avi``, else a :class:`PngSink` folder."""
    return VideoSink(out, fps) if is_video_path(out) else PngSink(out)


def video_info(path) -> dict:
    """``{"frames", "fps", "width", "height"}`` of a video, counted by decoding every frame."""
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        raise OSError(f"OpenCV cannot read {path}")
    try:
        n = 0
        while True:
            ok, _ = cap.read()
            if not ok:
                break
            n += 1
        return {"frames": n, "fps": float(cap.get(cv2.CAP_PROP_FPS)),
                "width": int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), "height": int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))}
    finally:
        cap.release()
