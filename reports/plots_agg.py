"""The report's Agg canvas: matplotlib's own renderer with this process's text work done once.

Text is about half of a report figure's drawing time in matplotlib 3.11: every string is laid out by
FreeType/libraqm again (``FT2Font._layout``, ~1.5 ms) and every glyph hinted and rasterised again
(``_render_glyph``), on each figure's own renderer, although a report draws the same tick labels,
axis labels and legend words hundreds of times. :class:`CachedTextRenderer` keeps, for this process:

- each string's layout (glyphs and their offsets), keyed by everything the layout depends on: the
  font properties, the string, the dpi, the hinting flags, the font features and language;
- each glyph's rasterised bitmap, keyed by the font file, size, dpi, glyph, slant/extend, angle, the
  hinting flags, antialiasing and the pen position's fraction of a pixel (1/64 px, FreeType's 26.6
  units): the same glyph at a position a whole number of pixels away is the same bitmap moved by that
  many pixels (FreeType rasterises the outline after adding the translation, so a whole-pixel shift
  moves every coordinate by a multiple of 64), so it is drawn there without rasterising it again;
- each non-math string's width, height and descent (matplotlib caches these per renderer only), and each
  font's ascent, descent and line gap (``_get_font_height_metrics``, which Text asks the renderer for first).

The pixels are the same as matplotlib's own renderer's (tests/test_report_speed.py compares them on
the report's figures). Mathtext keeps going through the process's one parser (:class:`AggCanvas`), its
glyphs through the bitmap cache. A forked process (a figure worker) keeps the caches: the bitmaps, metrics
and heights are numbers; the layouts hold FreeType fonts (FT2Font), which cannot be used across a fork (they
read their font files through the parent's file descriptors; two workers drawing with the parent's fonts
at once failed with "FT_Load_Glyph ... too many hints"; matplotlib empties its own font cache on fork for
the same reason), so a layout made before the fork takes the worker's own font of the same file when it is
next used (:func:`_own_fonts`). It starts its own mathtext parser.
"""

from __future__ import annotations

import functools
import math
import os
import struct
import zlib

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg, RendererAgg, get_hinting_flag
from matplotlib.font_manager import fontManager, get_font
from matplotlib.ft2font import FT2Font, RenderMode

FONT_HEIGHT_TABLES = (("OS/2", "sTypoLineGap", "sTypoAscender", "sTypoDescender"),
                      ("hhea", "lineGap", "ascent", "descent"))  # matplotlib's Text._get_layout's, in its order
CACHE_LIMIT = 200_000  # entries per cache before it is emptied (a validate report needs ~5,000 glyphs)


class CachedTextRenderer(RendererAgg):
    """RendererAgg whose text layouts, glyph bitmaps and text metrics are kept for this process."""

    layouts: dict = {}
    glyphs: dict = {}
    metrics: dict = {}
    heights: dict = {}

    @classmethod
    def forget(cls) -> None:
        cls.layouts.clear()
        cls.glyphs.clear()
        cls.metrics.clear()
        cls.heights.clear()

    @staticmethod
    def _bounded(cache: dict) -> dict:
        if len(cache) > CACHE_LIMIT:
            cache.clear()
        return cache

    def draw_text(self, gc, x, y, s, prop, angle, ismath=False, mtext=None):
        if ismath:
            return self.draw_mathtext(gc, x, y, s, prop, angle)
        flags = get_hinting_flag()
        features = mtext.get_fontfeatures() if mtext is not None else None
        language = mtext.get_language() if mtext is not None else None
        key = (prop.copy(), s, self.dpi, flags, _hashable(features), _hashable(language))
        got = self.layouts.get(key)
        items = None
        if got is not None:
            items = got[1] if got[0] == _FORKS[0] else _own_fonts(got[1])
            if items is not None and got[0] != _FORKS[0]:
                self.layouts[key] = (_FORKS[0], items)
        if items is None:
            font = self._prepare_font(prop)
            items = tuple((it.ft_object, it.glyph_index, it.x, it.y)
                          for it in font._layout(s, flags=flags, features=features, language=language))
            self._bounded(self.layouts)[key] = (_FORKS[0], items)
        size = prop.get_size_in_points()
        self._draw_text_glyphs_and_boxes(gc, x, y, angle, ((ft, size, gi, 0, 1, gx, gy) for ft, gi, gx, gy in items),
                                         [])

    def get_text_width_height_descent(self, s, prop, ismath):
        if ismath:  # mathtext (its parser caches) and TeX: matplotlib's own
            return super().get_text_width_height_descent(s, prop, ismath)
        key = (prop.copy(), s, self.dpi, get_hinting_flag())
        got = self.metrics.get(key)
        if got is None:
            got = super().get_text_width_height_descent(s, prop, ismath)
            self._bounded(self.metrics)[key] = got
        return got

    def _get_font_height_metrics(self, prop):
        """(ascent, descent, line gap) of prop's font in pixels, for Text._get_layout (matplotlib 3.11 asks the
        renderer first: its own way finds the font file and reads its OS/2 or hhea table for every string).
        The same arithmetic as matplotlib's, at the renderer's dpi (the figure's while it draws)."""
        key = (prop.copy(), self.dpi)
        got = self.heights.get(key)
        if got is None:
            font = get_font(fontManager._find_fonts_by_props(prop))
            got = (None, None, None)
            for table_name, gap_key, ascent_key, descent_key in FONT_HEIGHT_TABLES:
                table = font.get_sfnt_table(table_name)
                if table is None:
                    continue
                scale = 1 / font.get_sfnt_table("head")["unitsPerEm"] * prop.get_size_in_points() * self.dpi / 72
                got = (table[ascent_key] * scale, -table[descent_key] * scale, table[gap_key] * scale)
                break
            self._bounded(self.heights)[key] = got
        return got

    def _draw_text_glyphs_and_boxes(self, gc, x, y, angle, glyphs, boxes):
        """RendererAgg's, with each glyph's bitmap rasterised once per fraction-of-a-pixel position."""
        cos = math.cos(math.radians(angle))
        sin = math.sin(math.radians(angle))
        load_flags = get_hinting_flag()
        antialiased = bool(gc.get_antialiased())
        cache = self._bounded(self.glyphs)
        height = int(self.height)
        for font, size, glyph_index, slant, extend, dx, dy in glyphs:  # dy is upwards.
            pen_x = round(0x40 * (x + dx * cos - dy * sin))  # 26.6 fixed point; FreeType's y is upwards
            pen_y = round(0x40 * (self.height - y + dx * sin + dy * cos))
            key = (font.fname, font.face_index, size, self.dpi, glyph_index,
                   slant, extend, angle, load_flags, antialiased, pen_x & 63, pen_y & 63)
            hit = cache.get(key)
            if hit is None:
                font.set_size(size, self.dpi)
                matrix = 0x10000 * np.array([[cos, -sin], [sin, cos]]) @ [[extend, extend * slant], [0, 1]]
                font._set_transform(matrix.round().astype(int), [pen_x & 63, pen_y & 63])
                bitmap = font._render_glyph(glyph_index, load_flags,
                                            RenderMode.NORMAL if antialiased else RenderMode.MONO)
                buffer = bitmap.buffer
                if not antialiased:
                    buffer *= 0xff
                hit = cache[key] = (buffer, bitmap.left, bitmap.top)
            buffer, left, top = hit
            # draw_text_image's y is downwards & the bitmap bottom side; the whole pixels of the pen position
            self._renderer.draw_text_image(buffer, left + (pen_x >> 6), height - (top + (pen_y >> 6)) + buffer.shape[0],
                                           0, gc)
        if boxes:
            super()._draw_text_glyphs_and_boxes(gc, x, y, angle, (), boxes)


_FORKS = [0]  # forks this process descends from (its layouts made before the last one hold another process's fonts)
_OWN_FONTS: dict = {}  # this process's FT2Font of each font file, for the layouts made before its fork


def _own_fonts(items: tuple) -> tuple | None:
    """A layout made in the parent (before this process was forked) with this process's own FreeType fonts:
    the parent's FT2Font objects read their font files through file descriptors the fork shares (two
    processes rendering with them at once read each other's glyph data: "FT_Load_Glyph ... too many hints").
    The same glyphs at the same offsets, on this process's FT2Font of the same file (None: a face of a
    collection, laid out again)."""
    if any(ft.face_index != 0 for ft, *_ in items):
        return None
    out = []
    for ft, glyph_index, x, y in items:
        own = _OWN_FONTS.get(ft.fname)
        if own is None:
            own = _OWN_FONTS[ft.fname] = get_font(ft.fname)
        out.append((own, glyph_index, x, y))
    return tuple(out)


def _hashable(value):
    if isinstance(value, list):
        return tuple(_hashable(v) for v in value)
    return value


# The glyph-by-glyph text path this renderer caches is matplotlib 3.11's (pyproject allows older ones, whose
# RendererAgg draws a string as one bitmap): elsewhere the report draws with matplotlib's own RendererAgg.
TEXT_CACHE_SUPPORTED = hasattr(RendererAgg, "_draw_text_glyphs_and_boxes") and all(
    hasattr(FT2Font, name) for name in ("_layout", "_render_glyph", "_set_transform"))


class AggCanvas(FigureCanvasAgg):
    """An Agg canvas drawing with :class:`CachedTextRenderer`, whose renderers share this process's
    mathtext parser: matplotlib gives every renderer its own (MathTextParser caches its layouts per
    instance), so each figure laid out every α, β, ε and δ̇ label again (~4 ms each, ~280 times in a
    validate report). A parse depends only on its text, dpi, font and antialiasing, all in the cache's
    key: the pixels are the same."""

    _mathtext = None

    def get_renderer(self):
        w, h = self.get_width_height(physical=True)
        key = w, h, self.figure.dpi
        if self._lastKey != key:
            self.renderer = (CachedTextRenderer if TEXT_CACHE_SUPPORTED else RendererAgg)(w, h, self.figure.dpi)
            self._lastKey = key
        renderer = self.renderer
        if AggCanvas._mathtext is None:
            AggCanvas._mathtext = renderer.mathtext_parser
        renderer.mathtext_parser = AggCanvas._mathtext
        return renderer

    @classmethod
    def _forget_parser(cls) -> None:
        """After a fork: this process's own mathtext parser; the text caches are kept (the glyph bitmaps, the
        strings' metrics and the fonts' heights are numbers; each layout takes this process's fonts when next
        used, :func:`_own_fonts`): a figure worker forked after validate drew figures starts warm."""
        cls._mathtext = None
        _FORKS[0] += 1
        _OWN_FONTS.clear()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=AggCanvas._forget_parser)


TITLE_MARGIN_IN = 0.1  # a title's clear space at the figure's two edges, together (in)


@functools.lru_cache(maxsize=4096)
def _advance_pt(char: str, fontsize_pt: float) -> float:
    """One character's width (pt) in the figures' font as Agg draws it (measured once per character)."""
    from matplotlib.font_manager import FontProperties
    return RendererAgg(1, 1, 72).get_text_width_height_descent(char, FontProperties(size=fontsize_pt),
                                                               ismath=False)[0]


def title_lines(title: str, width_in: float, fontsize_pt: float) -> list[str]:
    """``title`` in lines at word boundaries that each fit in ``width_in`` less TITLE_MARGIN_IN, a line's
    width the sum of its characters' (Agg's rounding per glyph: a little wider than drawn, never
    narrower by more than kerning); a word longer than a line keeps a line of its own. A title wider
    than its figure was cut at both edges ("...dder-loss-unknown: frozen-time stability margins at the
    actuator co...", a half-width page figure of validate's report)."""
    room_pt = (width_in - TITLE_MARGIN_IN) * 72.0

    def width_pt(text: str) -> float:
        return sum(_advance_pt(c, fontsize_pt) for c in text)

    if width_pt(title) <= room_pt:
        return [title]
    lines, line = [], ""
    for word in title.split(" "):
        trial = f"{line} {word}" if line else word
        if line and width_pt(trial) > room_pt:
            lines.append(line)
            line = word
        else:
            line = trial
    return lines + [line]


PNG_COMPRESS_LEVEL = 3  # zlib's level (lossless at every level): level 6 was ~1.5x the time for ~2 % fewer bytes


def _png_chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)


def encode_png(rgba: np.ndarray, dpi: float) -> bytes:
    """An 8-bit PNG of an (height, width, 4) RGBA array: RGB when every pixel is opaque (the figures' white face:
    dropping the alpha channel loses nothing), else RGBA; ``dpi`` in its pHYs chunk as Pillow writes it; every
    scanline unfiltered (PNG filter 0) and zlib at PNG_COMPRESS_LEVEL. Pillow chose a filter for each scanline
    by trying all five: on the report's figures (mostly one flat colour, a few thousand distinct ones) that took
    ~3/4 of its encoding time for larger files (52.7 against 49.5 kB a figure): the same pixels, ~1/4 the CPU."""
    if rgba.ndim != 3 or rgba.shape[2] != 4 or rgba.dtype != np.uint8:
        raise ValueError(f"encode_png: an (h, w, 4) uint8 array expected, not {rgba.dtype} {rgba.shape}")
    height, width = rgba.shape[:2]
    opaque = bool((rgba[:, :, 3] == 255).all())
    pixels = rgba[:, :, :3] if opaque else rgba
    rows = np.zeros((height, 1 + width * pixels.shape[2]), np.uint8)  # each scanline: its filter byte (0), its pixels
    rows[:, 1:] = pixels.reshape(height, -1)
    ppm = int(dpi / 0.0254 + 0.5)  # pixels per metre
    return (b"\x89PNG\r\n\x1a\n"
            + _png_chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2 if opaque else 6, 0, 0, 0))
            + _png_chunk(b"pHYs", struct.pack(">IIB", ppm, ppm, 1))
            + _png_chunk(b"IDAT", zlib.compress(rows.tobytes(), PNG_COMPRESS_LEVEL))
            + _png_chunk(b"IEND", b""))
