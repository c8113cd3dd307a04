"""Figures for the self-contained page: PNGs re-encoded small enough to embed.

A figure is scaled down to at most `MAX_WIDTH` pixels wide (matplotlib's 200 dpi is more than a screen
needs), reduced to a 64-colour palette by octree (line plots hold few colours; the octree keeps a thin
line's hue where a median cut would drop it) and saved with Pillow's optimiser.
The smaller of this and the original is kept.
"""

from __future__ import annotations

import base64
import io
from functools import lru_cache
from pathlib import Path

from PIL import Image, UnidentifiedImageError

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
MAX_WIDTH = 720  # px: the page shows a figure at most 560 CSS px wide
LEAD_WIDTH = 1000  # px: a section's lead figure (e.g. a residual map), shown up to 680 CSS px wide
COLOURS = 64


def compress_png(data: bytes, max_width: int = MAX_WIDTH, colours: int = COLOURS) -> bytes:
    """A smaller PNG of the same picture (palette, optimised, at most `max_width` wide)."""
    with Image.open(io.BytesIO(data)) as im:
        im.load()
        rgb = im.convert("RGB") if im.mode != "RGB" else im
        if rgb.width > max_width:
            rgb = rgb.resize((max_width, round(rgb.height * max_width / rgb.width)), Image.Resampling.LANCZOS)
        pal = rgb.quantize(colors=colours, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE)
        buf = io.BytesIO()
        pal.save(buf, format="PNG", optimize=True)
    out = buf.getvalue()
    return out if len(out) < len(data) else data


@lru_cache(maxsize=512)
def _uri(path: str, mtime_ns: int, size: int, max_width: int) -> str | None:
    data = Path(path).read_bytes()
    if not data.startswith(PNG_SIGNATURE):
        return None
    try:
        data = compress_png(data, max_width)
    except (UnidentifiedImageError, OSError, ValueError):
        return None  # a PNG Pillow cannot decode, a browser would not show either
    return "data:image/png;base64," + base64.b64encode(data).decode("ascii")


def png_data_uri(path: Path, max_width: int = MAX_WIDTH) -> str | None:
    """`data:image/png;base64,...` of a compressed copy of a PNG file; None if unreadable or not a PNG."""
    try:
        st = path.stat()
    except OSError:
        return None
    try:
        return _uri(str(path.resolve()), st.st_mtime_ns, st.st_size, max_width)
    except OSError:
        return None
