"""numba's on-disk cache of the compiled engines, keyed on every source they are compiled from (issue 22).

numba keeps a kernel compiled with ``cache=True`` (in ``__pycache__`` beside its module, or
under ``NUMBA_CACHE_DIR``) and reuses it while the *file that defines it* is unchanged: its
index stores a stamp of that one file (its mtime and size, or a hash of its bytes in recent
numba). The engines' kernels compile in helpers from other files (the right-hand side of
:mod:`~microbeam.integrate.kernel_rhs`, the stages that :mod:`~microbeam.integrate.rk_codegen`
generates from the tableaux, the step-size rules, the status codes), so an edit of a helper
alone (a ``git pull``) left stale kernels that loaded silently.

Importing :mod:`microbeam.integrate` (before any kernel is defined) puts
:class:`SourceDigestLocator` first in numba's list of cache locators. For a function defined
in one of :func:`source_files` it finds the cache directory exactly as numba would (so a
user's ``NUMBA_CACHE_DIR`` is respected, and the in-tree ``__pycache__`` is used otherwise) and
keys the cache on :func:`source_digest`, a hash of the bytes of *every* file the compiled
kernels depend on (:data:`SOURCE_GLOBS`; a test checks that every module defining compiled
code, and every module such a module imports, is among them): the digest's first
:data:`TAG_LENGTH` hex digits are part of the names of the index and data files (numba's
disambiguator, ``<qualname>-<line>.<tag>.py311.nbi``) and the whole digest is the index's stamp.
An edit of any of those files (a ``git pull``) gives new names, so the next run compiles
afresh, and a process of another version running at the same time never reads these files;
a touch that leaves the bytes unchanged recompiles nothing.

Old files do not pile up: the first time a process uses a cache directory it deletes the
microbeam index and data files there whose names carry another tag (or none: numba's own
names from before this scheme); never those of its own tag. A process of another version
that is running meanwhile only finds its entries gone (numba then compiles, and saves them
again); a file that another process removed first is skipped, so the race crashes nobody.
Functions of other packages keep numba's own locators. (A user's
``NUMBA_CACHE_LOCATOR_CLASSES`` replaces numba's list, and this locator with it.)
"""

from __future__ import annotations

import fnmatch
import hashlib
import os
import re
from functools import cache
from pathlib import Path

from numba.core import caching

__all__ = ["SOURCE_GLOBS", "TAG_LENGTH", "SourceDigestLocator", "install", "source_digest", "source_files",
           "sweep_stale"]

#: The package's sources the compiled kernels depend on (globs relative to ``src/microbeam``).
SOURCE_GLOBS: tuple[str, ...] = (
    "integrate/*.py", "implement/kernel*.py", "implement/hybrid.py", "batch.py", "docstrings.py", "errors.py")

#: Hex digits of :func:`source_digest` in the names of the cache files.
TAG_LENGTH = 16

_PACKAGE = Path(__file__).resolve().parent.parent

# numba >= 0.61 names the class CacheImpl; 0.59 and 0.60 call it _CacheImpl.
_IMPL = getattr(caching, "CacheImpl", None) or caching._CacheImpl


def source_files(package: Path = _PACKAGE) -> tuple[Path, ...]:
    """The files of :data:`SOURCE_GLOBS` under ``package`` (resolved, sorted).

    Parameters
    ----------
    package : pathlib.Path
        The ``microbeam`` package directory (default: this installation's).

    Returns
    -------
    tuple of pathlib.Path
        Absolute paths, sorted; empty when the package is not a directory of files (a zip).
    """
    root = package.resolve()
    out = set()
    for pattern in SOURCE_GLOBS:
        folder, _, name = pattern.rpartition("/")
        try:
            entries = os.scandir(root / folder)
        except OSError:
            continue
        with entries:
            out.update(root / folder / e.name for e in entries
                       if fnmatch.fnmatchcase(e.name, name) and e.is_file())
    return tuple(sorted(out))


@cache
def source_digest(package: Path = _PACKAGE) -> str:
    """SHA-256 digest of the relative paths and bytes of :func:`source_files` (computed once per process).

    Parameters
    ----------
    package : pathlib.Path
        The ``microbeam`` package directory (default: this installation's).

    Returns
    -------
    str
        64 hex digits; the same for the same bytes whatever the files' mtimes.
    """
    h = hashlib.sha256()
    root = package.resolve()
    for p in source_files(package):
        h.update(p.relative_to(root).as_posix().encode() + b"\0")
        h.update(p.read_bytes())
        h.update(b"\0")
    return h.hexdigest()


@cache
def _keyed_files() -> frozenset[str]:
    return frozenset(os.path.realpath(p) for p in source_files())


def sweep_stale(cache_dir: str, stems: frozenset[str], tag: str) -> int:
    """Delete the index and data files of the modules ``stems`` in ``cache_dir`` not tagged ``tag``.

    Parameters
    ----------
    cache_dir : str
        A cache directory of numba's (``__pycache__`` or a folder under ``NUMBA_CACHE_DIR``).
    stems : frozenset of str
        Module names (file stems) whose cache files are microbeam's, e.g. ``"scalar_kernel"``.
    tag : str
        The current tag (:data:`TAG_LENGTH` hex digits of :func:`source_digest`); its files are kept.

    Returns
    -------
    int
        How many files this call deleted (a file another process deleted first is not counted;
        nothing here raises on a race or an unwritable directory).
    """
    try:
        with os.scandir(cache_dir) as entries:
            names = [e.name for e in entries]
    except OSError:
        return 0
    gone = 0
    for name in names:
        if not name.endswith((".nbi", ".nbc")) or name.split(".", 1)[0] not in stems:
            continue
        if re.search(rf"\.{tag}\.py\d", name):
            continue
        try:
            os.unlink(os.path.join(cache_dir, name))
            gone += 1
        except OSError:
            continue
    return gone


_SWEPT: set[str] = set()


def _sweep_once(cache_dir: str, tag: str) -> None:
    """:func:`sweep_stale` of ``cache_dir`` the first time this process uses it."""
    if cache_dir in _SWEPT:
        return
    _SWEPT.add(cache_dir)
    stems = frozenset(Path(p).stem for p in _keyed_files())
    sweep_stale(cache_dir, stems, tag)


class SourceDigestLocator(caching._CacheLocator):
    """numba's own locator of a function of :func:`source_files`, stamped with :func:`source_digest`.

    Parameters
    ----------
    inner : numba.core.caching._CacheLocator
        The locator numba would have used (where the cache lives).
    digest : str
        :func:`source_digest`: the index's stamp; its first :data:`TAG_LENGTH` digits tag the file names.
    """

    def __init__(self, inner: caching._CacheLocator, digest: str) -> None:
        self._inner = inner
        self._digest = digest

    def ensure_cache_path(self) -> None:
        """Create the cache directory and check that it is writable (numba's rule)."""
        self._inner.ensure_cache_path()

    def get_cache_path(self) -> str:
        """The directory numba's own locator chose."""
        return self._inner.get_cache_path()

    def get_source_stamp(self) -> str:
        """The digest of every source the kernels depend on (not the defining file's stamp)."""
        return "microbeam-sources:" + self._digest

    def get_disambiguator(self) -> str:
        """numba's own disambiguator (the function's first line) and the digest's tag."""
        return f"{self._inner.get_disambiguator()}.{self._digest[:TAG_LENGTH]}"

    @classmethod
    def from_function(cls, py_func, py_file: str) -> SourceDigestLocator | None:
        """The locator of ``py_func`` when ``py_file`` is one of :func:`source_files`, else ``None``.

        Parameters
        ----------
        py_func : function
            The Python function numba compiles.
        py_file : str
            The file that defines it.

        Returns
        -------
        SourceDigestLocator or None
            numba's first locator that accepts the function, wrapped; ``None`` for a function of
            another file (numba's own locators then take it).
        """
        if not isinstance(py_file, str) or os.path.realpath(py_file) not in _keyed_files():
            return None
        for other in _IMPL._locator_classes:
            if other is cls:
                continue
            inner = other.from_function(py_func, py_file)
            if inner is not None:
                digest = source_digest()
                _sweep_once(inner.get_cache_path(), digest[:TAG_LENGTH])
                return cls(inner, digest)
        return None


def install() -> None:
    """Put :class:`SourceDigestLocator` first among numba's cache locators (idempotent).

    Importing this module does it, so importing :mod:`microbeam.integrate`, which imports it
    before any kernel, keys every microbeam kernel on :func:`source_digest`.
    """
    if SourceDigestLocator not in _IMPL._locator_classes:
        _IMPL._locator_classes.insert(0, SourceDigestLocator)


install()
