"""The pictures in README.md and docs/: every image a page shows exists, and each is small
(<= 1 MB). docs/media/make_media.py regenerates them from the program."""

from __future__ import annotations

import re
from pathlib import Path

import imageio_ffmpeg
import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
IMAGE = re.compile(r"!\[[^\]]*\]\(([^)\s]+)\)")


def _images(page: Path) -> list[Path]:
    return [(page.parent / m).resolve() for m in IMAGE.findall(page.read_text())]


def test_the_readme_opens_with_a_moving_picture_and_a_screenshot():
    first = _images(ROOT / "README.md")[:2]
    assert [p.name for p in first] == ["pick_place.gif", "viewer.png"]


@pytest.mark.parametrize("page", ["README.md", "docs/viewer.md", "docs/animation.md",
                                  "docs/hardware.md"])
def test_the_pages_show_pictures_that_exist(page):
    images = _images(ROOT / page)
    assert images, f"{page} shows no picture"
    for p in images:
        assert p.is_file(), f"{page} shows {p}, which does not exist"
        assert p.stat().st_size <= 1_000_000, f"{p} is over 1 MB"


def test_the_gif_lasts_a_few_seconds_and_loops():
    gif = ROOT / "docs" / "media" / "pick_place.gif"
    frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(gif))
    assert frames >= 50 and 3.0 <= seconds <= 10.0
    data = gif.read_bytes()
    assert data[:6] == b"GIF89a" and b"NETSCAPE2.0" in data  # the loop extension
