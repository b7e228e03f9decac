"""The repository is self-contained: no file of the package, the tests or the docs sends
the reader to notes outside it or to an absolute path of the machine it was written on."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: Written in pieces so that this file does not match itself.
FORBIDDEN = ("MODEL-" + "NOTES", "../" + "shared", "/work" + "/", "/home" + "/")
SUFFIXES = {".py", ".md", ".yaml", ".yml", ".json", ".toml", ".cfg", ".txt", ".sh", ".xml"}


def _files() -> list[Path]:
    out = []
    for top in ("gripper_sim", "test", "docs"):
        out += [p for p in (ROOT / top).rglob("*") if p.is_file() and p.suffix in SUFFIXES]
    return sorted(out)


@pytest.mark.parametrize("needle", FORBIDDEN)
def test_no_file_names_outside_notes_or_absolute_paths(needle: str) -> None:
    hits = [
        str(p.relative_to(ROOT))
        for p in _files()
        if needle in p.read_text(encoding="utf-8", errors="replace")
    ]
    assert not hits, f"{needle!r} in {hits}"
