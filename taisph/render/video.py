"""Frame outputs: a PNG sequence, MP4 (H.264 through imageio-ffmpeg) and GIF (ffmpeg's own
encoder with a palette made from the whole clip). Frames are streamed to ffmpeg one at a time;
nothing is kept in memory.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import TaisphError
from .png import write_png

FORMATS = ("png", "mp4", "gif")
GIF_MAX_WIDTH = 640  # GIFs wider than this are scaled down (file size)


def parse_formats(text, flag: str = "--render") -> list[str]:
    """'png,mp4' -> ['png', 'mp4']; a TaisphError naming the flag for anything else."""
    items = [s.strip().lower() for s in str(text).split(",") if s.strip()]
    bad = [s for s in items if s not in FORMATS]
    if not items or bad:
        raise TaisphError(f"{flag} {text!r} is not allowed: a comma-separated list of "
                          f"{', '.join(FORMATS)} (e.g. png,mp4)")
    return list(dict.fromkeys(items))


def _ffmpeg():
    try:
        import imageio_ffmpeg
    except ImportError:
        raise TaisphError("video output needs the package imageio-ffmpeg: "
                          "pip install 'taisph[render]' (or pip install imageio-ffmpeg)") from None
    return imageio_ffmpeg


class PngSequence:
    def __init__(self, directory, size):
        self.dir = Path(directory)
        self.dir.mkdir(parents=True, exist_ok=True)
        for old in self.dir.glob("[0-9]" * 6 + ".png"):
            old.unlink()  # one run's frames only
        self.count = 0
        self.path = self.dir

    def add(self, rgb: np.ndarray):
        write_png(self.dir / f"{self.count:06d}.png", rgb, level=3)
        self.count += 1

    def close(self):
        pass


class FfmpegVideo:
    """MP4 (libx264, yuv420p) or GIF; ``add`` takes (h, w, 3) uint8 frames of the given size."""

    def __init__(self, path, size, fps=25.0, fmt="mp4"):
        ff = _ffmpeg()
        w, h = size
        self.path, self.size, self.count = Path(path), (w, h), 0
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if fmt == "mp4":
            # yuv420p wants even sizes: pad by one black row/column where needed
            self._pad = (w % 2, h % 2)
            kw = dict(codec="libx264", pix_fmt_out="yuv420p", quality=8, macro_block_size=1,
                      output_params=["-movflags", "+faststart"])
        elif fmt == "gif":
            self._pad = (0, 0)
            scale = f"scale={GIF_MAX_WIDTH}:-1:flags=lanczos," if w > GIF_MAX_WIDTH else ""
            kw = dict(codec="gif", pix_fmt_out="pal8", macro_block_size=1, output_params=[
                "-vf", f"{scale}split[a][b];[a]palettegen=stats_mode=diff[p];[b][p]paletteuse",
                "-loop", "0"])
        else:
            raise TaisphError(f"video format {fmt!r} is not allowed: mp4 or gif")
        self._gen = ff.write_frames(str(self.path), (w + self._pad[0], h + self._pad[1]),
                                    fps=float(fps), ffmpeg_log_level="error", **kw)
        self._gen.send(None)

    def add(self, rgb: np.ndarray):
        h, w = rgb.shape[:2]
        if (w, h) != self.size:
            raise TaisphError(f"frame size {w}x{h} is not allowed here: this video is "
                              f"{self.size[0]}x{self.size[1]}")
        if any(self._pad):
            rgb = np.pad(rgb, ((0, self._pad[1]), (0, self._pad[0]), (0, 0)))
        self._gen.send(np.ascontiguousarray(rgb, dtype=np.uint8))
        self.count += 1

    def close(self):
        if self._gen is not None:
            self._gen.close()
            self._gen = None


class FrameWriter:
    """The outputs of ``taisph run --render``: ``DIR/frames/NNNNNN.png``, ``DIR/movie.mp4``,
    ``DIR/movie.gif``."""

    def __init__(self, out_dir, formats, size, fps=25.0):
        out = Path(out_dir)
        self.sinks = []
        if "png" in formats:
            self.sinks.append(PngSequence(out / "frames", size))
        for fmt in ("mp4", "gif"):
            if fmt in formats:
                self.sinks.append(FfmpegVideo(out / f"movie.{fmt}", size, fps, fmt))

    def add(self, rgb):
        for s in self.sinks:
            s.add(rgb)

    def close(self):
        for s in self.sinks:
            s.close()

    def paths(self):
        return [s.path for s in self.sinks]


def count_video_frames(path) -> int:
    """Decode a video file (MP4 through ffmpeg, GIF through ffmpeg too) and count its frames."""
    ff = _ffmpeg()
    gen = ff.read_frames(str(path))
    next(gen)  # the first item is the stream's metadata, not a frame
    n = 0
    for _ in gen:
        n += 1
    return n
