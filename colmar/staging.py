"""Result folders written so that an interruption leaves no truncated file and nothing that reads as a result.

Files go to a hidden staging folder inside the result folder; when every one is complete they are moved
in (`os.replace`, atomic on one file system), the marker file (what makes the folder a result, e.g.
episode.json or metrics.json) last. The old marker is removed first, so a result being replaced stops
being one before any of its files change.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from pathlib import Path


@contextlib.contextmanager
def staged_result(folder: str | Path, marker: str, keep_on_failure: tuple[str, ...] = ()):
    """Yields the staging folder to write into. On success every file written there moves into `folder`,
    `marker` last; on failure only the files named in `keep_on_failure` (those already complete, e.g. a
    fit that took minutes) move in, and no marker."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / marker).unlink(missing_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=".staging-", dir=folder))
    try:
        try:
            yield staging
        except BaseException:
            for name in keep_on_failure:
                if (staging / name).is_file():
                    os.replace(staging / name, folder / name)
            raise
        names = sorted(path.name for path in staging.iterdir() if path.name != marker)
        for name in [*names, marker]:
            os.replace(staging / name, folder / name)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def write_atomically(path: str | Path, data: bytes | str) -> None:
    """`data` at `path`, whole or not at all: written beside it under a hidden name, then renamed over it."""
    path = Path(path)
    partial = path.with_name(f".{path.name}.partial")
    try:
        if isinstance(data, str):
            partial.write_text(data)
        else:
            partial.write_bytes(data)
        os.replace(partial, path)
    finally:
        partial.unlink(missing_ok=True)
