"""`vvroll list` and `vvroll campaign list`: one aligned line per built-in, its description whole
words on one line and cut only where it says so ("...").

Before: names padded to a fixed 26 (14) characters, so the longer names pushed their description
out of the column, and each description was its file's first physical line, cut mid-sentence
("... with the elevator's effectiveness halved at 1 s,") with nothing saying it was cut."""

from __future__ import annotations

import contextlib
import io

from harness import scenario as scen
from harness.campaign import spec as cspec
from harness.cli import main
from harness.cli.printing import listing_lines


def _lines(argv: list[str]) -> list[str]:
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(argv) == 0
    return buf.getvalue().splitlines()


def _check(lines: list[str], names: list[str], descriptions: list[str]) -> None:
    assert [line.split()[0] for line in lines] == names
    starts = set()
    for line, name, description in zip(lines, names, descriptions):
        words = " ".join(description.split())
        text = line[len(name):].lstrip()
        text = text.split("  ", 1)[1].lstrip()        # past the duration / run count
        starts.add(len(line) - len(text))
        assert text == words or (text.endswith("...") and words.startswith(text[:-3].rstrip(" ,;:."))), line
    assert len(starts) == 1, "every description starts in one column"


def test_vvroll_list_aligns_and_says_where_it_cut():
    names = scen.builtin_names()
    _check(_lines(["list"]), names, [scen.resolve(n).description for n in names])


def test_campaign_list_aligns_and_says_where_it_cut():
    names = cspec.builtin_names()
    _check(_lines(["campaign", "list"]), names, [cspec.resolve(n).description for n in names])


def test_listing_lines_fit_the_width_and_cut_at_a_word():
    lines = listing_lines([("a", "1 s", "one two three four five six seven eight nine ten"),
                           ("longer-name", "10 s", "short")], width=40)
    assert lines[1] == "longer-name  10 s  short"
    assert lines[0].startswith("a             1 s  one two") and lines[0].endswith("...")
    assert len(lines[0]) <= 40 and "  one two three four five six seven eight nine ten" not in lines[0]
