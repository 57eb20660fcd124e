"""The comparison sheet: tiles, labels, figures and one colour bar, as a PNG.

Text is drawn by Blender's own font engine (``blf``, with Blender's bundled
default font) into an ``imbuf.types.ImBuf``; tiles, the colour bar and the
text layer are composed with OpenImageIO (Blender's bundled copy):
``ImageBufAlgo.fill``, ``resize``/``resample``, ``paste`` and ``over``.

Font sizes are fixed in sheet pixels, so the labels read the same at 100 %
zoom whatever the render size; the tiles are scaled (never the text) so that
the sheet stays within about :data:`MAX_WIDTH` pixels wide.

Arrays handed in are display-encoded (sRGB) float ``(h, w, 4)``, row 0 at the
top, as they appear on the sheet. Every laid-out item has a box
``[x, y, w, h]`` in sheet pixels (x to the right, y down from the top); the
boxes are returned (and stored in compare.json) so that the layout can be
checked against the written pixels.
"""

from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass, field

import numpy as np

#: The sheet's width target in pixels (tiles shrink to stay within it).
MAX_WIDTH = 2400
#: Tiles narrower than this are enlarged by a whole factor (nearest pixel), so that small renders can be seen.
MIN_TILE_WIDTH = 240
#: Display-encoded background of the sheet (RGBA).
BACKGROUND = (0.08, 0.08, 0.08, 1.0)
#: Font sizes in pixels.
TITLE_SIZE, SUBTITLE_SIZE, HEAD_SIZE, FIGURE_SIZE = 24, 16, 20, 15
PAD, GAP = 16, 12
COLOURS = {
    "title": (1.0, 1.0, 1.0, 1.0),
    "subtitle": (0.78, 0.78, 0.78, 1.0),
    "head": (0.95, 0.88, 0.55, 1.0),
    "row": (0.95, 0.88, 0.55, 1.0),
    "figure": (0.88, 0.88, 0.88, 1.0),
    "figure_main": (1.0, 1.0, 1.0, 1.0),
    "scale": (0.88, 0.88, 0.88, 1.0),
}


def heat_colours(t: np.ndarray) -> np.ndarray:
    """The heat map's colour ramp: ``t`` in [0, 1] (any shape) -> display RGB
    ``t.shape + (3,)`` float32: black, red, yellow, white."""
    t = np.clip(np.asarray(t, np.float64), 0.0, 1.0)
    return np.stack([np.clip(3 * t, 0, 1), np.clip(3 * t - 1, 0, 1), np.clip(3 * t - 2, 0, 1)],
                    axis=-1).astype(np.float32)


@dataclass
class Cell:
    """One tile of the sheet and the lines of figures under it."""

    image: np.ndarray                      #: (h, w, 4) float32, display-encoded, row 0 at the top
    figures: list = field(default_factory=list)   #: lines of text under the tile; the first is emphasised


@dataclass
class ColourBar:
    """The heat map's scale: ``top`` is the value drawn white (the ramp's end)."""

    top: float
    ticks: list                            #: values in [0, top] that get a tick and a number
    caption: list                          #: lines of text above the bar
    bar_width: int = 720
    bar_height: int = 20


# --------------------------------------------------------------------------- text

def font_id() -> int:
    """Blender's bundled default font (``blf`` id 0)."""
    return 0


def _metrics(size: int) -> tuple[int, int]:
    """(baseline offset from the box top, box height) for a line of ``size`` px."""
    return int(math.ceil(0.95 * size)), int(math.ceil(1.32 * size))


def text_width(text: str, size: int) -> int:
    import blf

    fid = font_id()
    blf.size(fid, size)
    return int(math.ceil(blf.dimensions(fid, text)[0]))


@dataclass
class Text:
    text: str
    x: int
    y: int                                 #: top of the line's box
    size: int
    role: str

    @property
    def box(self) -> list:
        """[x, y, w, h]: the advance width plus 2 px either side, the line's full height."""
        _, h = _metrics(self.size)
        return [self.x - 2, self.y, text_width(self.text, self.size) + 4, h]


def wrap(parts: list, size: int, width: int, sep: str = " · ") -> list:
    """Join ``parts`` with ``sep`` into as few lines as fit ``width`` px; a part wider than a line is
    broken between words."""
    lines, line = [], ""
    for part in parts:
        trial = part if not line else line + sep + part
        if text_width(trial, size) <= width:
            line = trial
            continue
        if line:
            lines.append(line)
        line = ""
        for word in part.split(" "):
            trial = word if not line else line + " " + word
            if line and text_width(trial, size) > width:
                lines.append(line)
                line = word
            else:
                line = trial
    if line:
        lines.append(line)
    return lines


def _draw_text_layer(texts: list, W: int, H: int):
    """Every text drawn with blf into one transparent W x H ImBuf, read back as an OpenImageIO ImageBuf
    (premultiplied RGBA, row 0 at the top)."""
    import blf
    import imbuf
    import OpenImageIO as oiio

    fid = font_id()
    buf = imbuf.new((W, H))
    with blf.bind_imbuf(fid, buf):
        for t in texts:
            blf.size(fid, t.size)
            blf.color(fid, *COLOURS[t.role])
            base, _ = _metrics(t.size)
            blf.position(fid, t.x, H - (t.y + base), 0)   # the ImBuf's row 0 is at the bottom
            blf.draw_buffer(fid, t.text)
    folder = tempfile.mkdtemp(prefix="shading_lab_text_")
    path = os.path.join(folder, "text.png")
    try:
        imbuf.write(buf, filepath=path)
        layer = oiio.ImageBuf(path)
        layer.read(force=True)
        return layer.copy()
    finally:
        buf.free()
        if os.path.exists(path):
            os.remove(path)
        os.rmdir(folder)


# --------------------------------------------------------------------------- layout

def tile_scale(w0: int, ncols: int, fixed: int, max_width: int = MAX_WIDTH) -> tuple[float, bool]:
    """(scale of a ``w0`` px wide tile, whether it is enlarged by whole pixels) so that
    ``ncols`` tiles and ``fixed`` px of margins fit ``max_width``."""
    fit = max((max_width - fixed) / max(ncols, 1), 16)
    if w0 > fit:
        return fit / w0, False
    if w0 < MIN_TILE_WIDTH:
        return float(max(1, min(MIN_TILE_WIDTH // w0, int(fit // w0)))), True
    return 1.0, False


def compose(path: str, title: list, heads: list, rows: list, bar: ColourBar | None = None,
            write_atomic=None, max_width: int = MAX_WIDTH) -> dict:
    """Lay out and write the sheet as an 8-bit PNG at ``path``.

    ``title``: lines of the title block (the first is large, the others are
    wrapped lists of parts or plain strings); ``heads``: one column head per
    tile column; ``rows``: ``[(row head, [Cell, ...]), ...]``, all tiles of
    one size. Returns the layout: ``{"size": [W, H], "tiles": {"r,c": box},
    "texts": [{"text", "role", "box"}], "colour_bar": box}``."""
    import OpenImageIO as oiio
    from OpenImageIO import ImageBufAlgo

    ncols = max(len(cells) for _, cells in rows)
    h0, w0 = rows[0][1][0].image.shape[:2]
    line_f = _metrics(FIGURE_SIZE)[1]
    row_head_w = max(text_width(r, HEAD_SIZE) for r, _ in rows) + 2 * PAD
    scale, enlarge = tile_scale(w0, ncols, row_head_w + PAD + ncols * GAP, max_width)
    tw, th = max(1, round(w0 * scale)), max(1, round(h0 * scale))
    col_w = []
    for c in range(ncols):
        widths = [tw]
        if c < len(heads):
            widths.append(text_width(heads[c], HEAD_SIZE))
        for _, cells in rows:
            if c < len(cells):
                widths += [text_width(s, FIGURE_SIZE) for s in cells[c].figures]
        col_w.append(max(widths) + GAP)
    W = row_head_w + sum(col_w) + PAD
    if bar is not None:
        W = max(W, bar.bar_width + 4 * PAD)
    W = max(W, 720)
    texts = []
    y = PAD
    for k, line in enumerate(title):
        size, role = (TITLE_SIZE, "title") if k == 0 else (SUBTITLE_SIZE, "subtitle")
        for part in wrap(line if isinstance(line, list) else [line], size, W - 2 * PAD):
            texts.append(Text(part, PAD, y, size, role))
            y += _metrics(size)[1]
    y += GAP
    xs = [row_head_w + sum(col_w[:c]) for c in range(ncols)]
    for c, head in enumerate(heads[:ncols]):
        texts.append(Text(head, xs[c], y, HEAD_SIZE, "head"))
    y += _metrics(HEAD_SIZE)[1] + 4
    tiles = {}
    placed = []
    for r, (row_head, cells) in enumerate(rows):
        texts.append(Text(row_head, PAD, y + th // 2 - _metrics(HEAD_SIZE)[1] // 2, HEAD_SIZE, "row"))
        nlines = max(len(cell.figures) for cell in cells)
        for c, cell in enumerate(cells):
            tiles[f"{r},{c}"] = [xs[c], y, tw, th]
            placed.append((cell.image, xs[c], y))
            for k, line in enumerate(cell.figures):
                texts.append(Text(line, xs[c], y + th + 4 + k * line_f, FIGURE_SIZE,
                                  "figure_main" if k == 0 else "figure"))
        y += th + 4 + nlines * line_f + GAP
    bar_box = None
    if bar is not None:
        y += GAP
        for line in bar.caption:
            for part in wrap(line if isinstance(line, list) else [line], FIGURE_SIZE, W - 2 * PAD):
                texts.append(Text(part, PAD, y, FIGURE_SIZE, "scale"))
                y += line_f
        y += 6
        bx = 2 * PAD
        bar_box = [bx, y, bar.bar_width, bar.bar_height + 6]      # the bar and its tick marks
        y += bar.bar_height + 8
        for v in bar.ticks:
            label = f"{v:g}" if v < bar.top else f"≥ {v:g}"
            xt = bx + round(v / bar.top * (bar.bar_width - 1))
            texts.append(Text(label, xt - text_width(label, FIGURE_SIZE) // 2, y, FIGURE_SIZE, "scale"))
        y += line_f
    H = y + PAD

    sheet = oiio.ImageBuf(oiio.ImageSpec(W, H, 4, oiio.FLOAT))
    ImageBufAlgo.fill(sheet, BACKGROUND)
    for image, x, yy in placed:
        src = _to_buf(image)
        if (tw, th) != (w0, h0):
            roi = oiio.ROI(0, tw, 0, th, 0, 1, 0, 4)
            src = ImageBufAlgo.resample(src, False, roi) if enlarge else ImageBufAlgo.resize(src, roi=roi)
        ImageBufAlgo.paste(sheet, x, yy, 0, 0, src)
    if bar is not None:
        bx, by, bw, _ = bar_box
        ramp = np.ones((bar.bar_height, bw, 4), np.float32)
        ramp[..., :3] = heat_colours(np.linspace(0.0, 1.0, bw))[None]
        ImageBufAlgo.paste(sheet, bx, by, 0, 0, _to_buf(ramp))
        for v in bar.ticks:
            xt = bx + round(v / bar.top * (bw - 1))
            ImageBufAlgo.fill(sheet, (0.9, 0.9, 0.9, 1.0), oiio.ROI(xt, xt + 1, by + bar.bar_height,
                                                                    by + bar.bar_height + 6, 0, 1, 0, 4))
    layer = _draw_text_layer(texts, W, H)
    final = ImageBufAlgo.over(layer, sheet)

    def writer(tmp):
        if not final.write(tmp, oiio.UINT8):
            raise OSError(f"{path}: cannot write the sheet: {final.geterror()}")
    (write_atomic or (lambda p, f: f(p)))(path, writer)
    return {"size": [W, H], "tiles": tiles, "colour_bar": bar_box,
            "texts": [{"text": t.text, "role": t.role, "box": t.box} for t in texts]}


def _to_buf(arr: np.ndarray):
    import OpenImageIO as oiio

    arr = np.ascontiguousarray(arr, np.float32)
    h, w = arr.shape[:2]
    buf = oiio.ImageBuf(oiio.ImageSpec(w, h, 4, oiio.FLOAT))
    buf.set_pixels(oiio.ROI(0, w, 0, h, 0, 1, 0, 4), arr)
    return buf
