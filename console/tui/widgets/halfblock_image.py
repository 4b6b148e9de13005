"""An RGB picture drawn with half-block characters: each cell is ``▀`` with the upper pixel as
foreground and the lower one as background colour, so one text row shows two pixel rows. Works
in any colour terminal (Rich maps the colours down to 256 or 16 when needed)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from rich.color import Color
from rich.segment import Segment
from rich.style import Style
from rich.text import Text
from textual import events
from textual.geometry import Size
from textual.message import Message
from textual.reactive import reactive
from textual.strip import Strip
from textual.widget import Widget

UInt8Array = NDArray[np.uint8]


def resize_nearest(rgb: UInt8Array, width: int, height: int) -> UInt8Array:
    """Nearest-neighbour resize of ``rgb`` (H, W, 3) to (height, width, 3)."""
    h, w = rgb.shape[:2]
    rows = np.minimum((np.arange(height) * h / height).astype(int), h - 1)
    cols = np.minimum((np.arange(width) * w / width).astype(int), w - 1)
    return rgb[rows][:, cols]


def halfblock_lines(rgb: UInt8Array, width: int, rows: int) -> list[list[Segment]]:
    """Segments of ``rows`` text rows of ``width`` cells showing ``rgb`` (H, W, 3), aspect kept
    (letterboxed)."""
    h, w = rgb.shape[:2]
    scale = min(width / w, 2 * rows / h)
    pw, ph = max(1, int(w * scale)), max(2, int(h * scale) // 2 * 2)
    img = resize_nearest(rgb, pw, ph)
    pad = (width - pw) // 2
    lines: list[list[Segment]] = []
    cache: dict[tuple[int, ...], Style] = {}
    for r in range(rows):
        segs: list[Segment] = [Segment(" " * pad)] if pad else []
        if 2 * r + 1 < ph:
            top, bottom = img[2 * r], img[2 * r + 1]
            for c in range(pw):
                key = (*top[c].tolist(), *bottom[c].tolist())
                style = cache.get(key)
                if style is None:
                    style = Style(color=Color.from_rgb(*key[:3]),
                                  bgcolor=Color.from_rgb(*key[3:]))
                    cache[key] = style
                segs.append(Segment("▀", style))
        segs.append(Segment(" " * max(0, width - pad - (pw if 2 * r + 1 < ph else 0))))
        lines.append(segs)
    return lines


class HalfblockImage(Widget):
    """Shows ``image`` (H, W, 3) uint8 scaled to the widget, or ``message`` when None.

    The picture is scaled to the widget's size at every render (resizing the terminal
    re-scales it); :class:`Resized` tells the screen the new size, so that a picture drawn for
    a shape (a plot) can be drawn again for the new one.
    """

    class Resized(Message):
        """The widget's content size changed (columns, rows)."""

        def __init__(self, image: HalfblockImage, size: Size) -> None:
            super().__init__()
            self.image = image
            self.size = size

        @property
        def control(self) -> HalfblockImage:
            return self.image

    DEFAULT_CSS = """
    HalfblockImage { height: 1fr; width: 1fr; }
    """

    image: reactive[UInt8Array | None] = reactive(None, always_update=True)
    message: reactive[str] = reactive("no picture")

    def on_resize(self, event: events.Resize) -> None:
        self.post_message(self.Resized(self, event.size))

    def render_line(self, y: int) -> Strip:
        width, height = self.size.width, self.size.height
        if self.image is None or width <= 0 or height <= 0:
            text = self.message if y == height // 2 else ""
            return Strip([Segment(text.center(width)[:width])])
        lines = self._lines(width, height)
        return Strip(lines[y]) if y < len(lines) else Strip.blank(width)

    def _lines(self, width: int, height: int) -> list[list[Segment]]:
        key = (id(self.image), width, height)
        if getattr(self, "_key", None) != key:
            assert self.image is not None
            self._cached = halfblock_lines(self.image, width, height)
            self._key = key
        return self._cached

    def as_text(self) -> Text:
        """Plain description for tests."""
        return Text(self.message if self.image is None else f"image {self.image.shape}")
