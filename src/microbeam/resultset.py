"""All-or-nothing directories of results: a manifest with digests, written last and checked by readers.

A command that writes several files into one directory (``reproduce --out``) is a *result set*.
Each file is written atomically (:func:`microbeam.io.atomic_path`), but a process killed between
two files would leave new files beside old ones. So a result set is written in this order:

1. :func:`begin_result_set` removes the previous ``MANIFEST.json`` and the set's *markers* (the
   files a person reads as "the run finished", e.g. ``summary.json`` and ``report.html``) and
   fsyncs the directory: from here on the directory is visibly incomplete;
2. the files are written (each atomically);
3. :func:`finish_result_set` writes ``MANIFEST.json`` -- the SHA-256 and size of every file of
   the set -- atomically, last.

A reader calls :func:`check_result_set`: the set is complete only if the manifest exists and
every file it lists has its digest. A kill at any moment therefore leaves either the previous
complete set (killed before step 1 finished), an incomplete set with no manifest, or the new
complete set -- never a mixed set that passes the check.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from collections.abc import Iterable
from pathlib import Path

from microbeam.io import fsync_path, make_dirs_durable, remove_stale_temporaries, write_json_atomic

__all__ = ["MANIFEST", "begin_result_set", "check_result_set", "finish_result_set"]

#: Name of the manifest file of a result set.
MANIFEST = "MANIFEST.json"
_FORMAT = "microbeam-result-set/1"


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def begin_result_set(out: str | os.PathLike, markers: Iterable[str]) -> list[str]:
    """Mark ``out`` incomplete before writing a new result set into it (step 1 of the module docstring).

    Parameters
    ----------
    out : str or PathLike
        The result directory (created if missing).
    markers : iterable of str
        File names (in ``out``) that say "complete" to a person; removed with the manifest.

    Returns
    -------
    list of str
        Stale temporary files of killed writes that were removed (to report).
    """
    d = Path(out)
    make_dirs_durable(d)
    removed = [str(p) for p in remove_stale_temporaries(d)]
    for name in (MANIFEST, *markers):
        with contextlib.suppress(FileNotFoundError):
            (d / name).unlink()
    fsync_path(d)
    return removed


def finish_result_set(out: str | os.PathLike, files: Iterable[str | os.PathLike], *, kind: str) -> Path:
    """Write the manifest of a complete result set, last (step 3 of the module docstring).

    Parameters
    ----------
    out : str or PathLike
        The result directory.
    files : iterable of str or PathLike
        Every file of the set (inside ``out``).
    kind : str
        What wrote the set (e.g. ``"reproduce"``).

    Returns
    -------
    Path
        The manifest.
    """
    d = Path(out)
    entries = {}
    for f in files:
        p = Path(f)
        entries[os.path.relpath(p, d)] = {"sha256": _sha256(p), "bytes": p.stat().st_size}
    write_json_atomic({"format": _FORMAT, "kind": kind, "files": entries}, d / MANIFEST)
    return d / MANIFEST


def check_result_set(out: str | os.PathLike) -> list[str]:
    """What is wrong with the result set in ``out`` (an empty list: it is complete and intact).

    Parameters
    ----------
    out : str or PathLike
        The result directory.

    Returns
    -------
    list of str
        One sentence per problem: no manifest (the write did not finish), a manifest that
        cannot be read, a listed file that is missing or whose SHA-256 differs.
    """
    d = Path(out)
    m = d / MANIFEST
    if not m.is_file():
        return [f"{str(d)!r} has no {MANIFEST}: the run that wrote it did not finish (or predates "
                f"manifests); its files may mix two runs -- run the command again"]
    try:
        manifest = json.loads(m.read_text(encoding="utf-8"))
        files = manifest["files"]
        if manifest.get("format") != _FORMAT or not isinstance(files, dict):
            raise ValueError("unknown format")
    except (OSError, ValueError, KeyError, TypeError) as exc:
        return [f"{str(m)!r} cannot be read ({type(exc).__name__}); run the command again"]
    problems = []
    for name, entry in sorted(files.items()):
        p = d / name
        if not p.is_file():
            problems.append(f"{name} is listed in {MANIFEST} but missing")
        elif not isinstance(entry, dict) or _sha256(p) != entry.get("sha256"):
            problems.append(f"{name} differs from the file the run wrote (SHA-256 mismatch)")
    return problems
