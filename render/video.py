"""Frames to a video file: MP4 (H.264 through imageio-ffmpeg) or an animated GIF (Pillow)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

VIDEO_SUFFIXES = (".mp4", ".gif")


class VideoWriter:
    """Append (H, W, 3) uint8 frames, then close(). MP4 frames stream to ffmpeg; GIF frames are kept until
    close, so keep GIFs short."""

    def __init__(self, path, fps: float):
        self.path = Path(path)
        self.suffix = self.path.suffix.lower()
        if self.suffix not in VIDEO_SUFFIXES:
            raise ValueError(f"{self.path}: video must end in {' or '.join(VIDEO_SUFFIXES)}")
        self.fps = float(fps)
        self.frames_written = 0
        self._writer = None
        self._gif_frames = []

    def append(self, image: np.ndarray) -> None:
        if self.suffix == ".gif":
            from PIL import Image
            self._gif_frames.append(Image.fromarray(image).quantize(colors=256, method=Image.Quantize.MEDIANCUT))
        else:
            if self._writer is None:
                import imageio.v2 as imageio
                self._writer = imageio.get_writer(self.path, fps=self.fps, codec="libx264", quality=8,
                                                  macro_block_size=1, pixelformat="yuv420p",
                                                  ffmpeg_log_level="error")
            h, w = image.shape[:2]
            # yuv420p needs even sides: repeat the last row/column when odd
            image = np.pad(image, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")
            self._writer.append_data(image)
        self.frames_written += 1

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None
        if self._gif_frames:
            first, rest = self._gif_frames[0], self._gif_frames[1:]
            first.save(self.path, save_all=True, append_images=rest, loop=0,
                       duration=max(20, round(1000 / self.fps)), disposal=1)
            self._gif_frames = []
