"""The files a reader reads: files as given, directories expanded to their files of its patterns."""
from __future__ import annotations

from pathlib import Path

from .tracks import DataFormatError


def expand_files(source: str, patterns, paths) -> list[Path]:
    """Files as given; directories expand to their files matching ``patterns`` (glob, sorted),
    for the reader of ``source`` (named in the errors)."""
    out = []
    for p in map(Path, paths):
        if p.is_dir():
            found = sorted(f for pat in patterns for f in p.glob(pat))
            if not found:
                raise DataFormatError(f"{p}: no files matching {patterns} for --source {source}")
            out.extend(found)
        elif p.is_file():
            out.append(p)
        else:
            raise DataFormatError(f"{p}: no such file or directory")
    if not out:
        raise DataFormatError("no input paths given")
    return out


