"""Read the pickles of the TAP-Vid benchmark without running the code a pickle may carry.

A pickle can name any importable callable and have the loader call it (``os.system``, ``builtins.eval``,
``subprocess.Popen``, …). :func:`load_tapvid_pickle` admits only what the official TAP-Vid files hold —
NumPy arrays (``_reconstruct`` / ``_frombuffer`` of ``numpy.core`` and ``numpy._core``), dtypes and
scalars, ``collections.OrderedDict`` and the ``_codecs.encode(…, "latin1")`` that protocols 0–2 use
for bytes — besides the plain values pickle builds itself (dict, list, tuple, str, bytes, int, float,
bool, None). Anything else is refused before it is called, with one line naming the file and the name.
:func:`load_restricted` reads one such object from an open file (the object arrays of TAPVid-3D npz files).
"""

from __future__ import annotations

import collections
import pickle
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from gsdit.errors import InputError

__all__ = ["ALLOWED_GLOBALS", "RefusedGlobal", "load_restricted", "load_tapvid_pickle"]


class RefusedGlobal(pickle.UnpicklingError):
    """The pickle names a callable or class outside :data:`ALLOWED_GLOBALS`."""


def _numpy_core(name: str, attr: str) -> Any:
    """``numpy._core.<name>.<attr>`` (NumPy ≥ 2), else ``numpy.core.<name>.<attr>`` (NumPy 1.x)."""
    core = getattr(np, "_core", None)
    mod = getattr(core, name, None) if core is not None else None
    if mod is None or not hasattr(mod, attr):
        mod = getattr(np.core, name)
    return getattr(mod, attr)


def _reconstruct(subtype: Any, shape: Any, dtype: Any) -> np.ndarray:
    """NumPy's array reconstructor, for plain ``ndarray`` only (no subclass with its own state)."""
    if subtype is not np.ndarray:
        raise RefusedGlobal(f"an array of type {subtype!r} (only numpy.ndarray)")
    return _numpy_core("multiarray", "_reconstruct")(subtype, shape, dtype)


def _encode(obj: Any, encoding: str = "latin1", errors: str = "strict") -> bytes:
    """``_codecs.encode`` as protocols 0–2 use it for bytes: a str in latin-1, nothing else."""
    if not isinstance(obj, str) or encoding not in ("latin1", "latin-1") or errors != "strict":
        raise RefusedGlobal(f"_codecs.encode with {type(obj).__name__} / {encoding!r} (only str in latin1)")
    return obj.encode("latin1")


def _allowed() -> dict[tuple[str, str], Any]:
    out: dict[tuple[str, str], Any] = {
        ("numpy", "ndarray"): np.ndarray,
        ("numpy", "dtype"): np.dtype,
        ("_codecs", "encode"): _encode,
        ("collections", "OrderedDict"): collections.OrderedDict,
    }
    for core in ("numpy.core", "numpy._core"):
        out[(f"{core}.multiarray", "_reconstruct")] = _reconstruct
        out[(f"{core}.multiarray", "scalar")] = _numpy_core("multiarray", "scalar")
        out[(f"{core}.numeric", "_frombuffer")] = _numpy_core("numeric", "_frombuffer")
    for value in (dict, list, tuple, str, bytes, bytearray, int, float, bool, set, frozenset):
        out[("builtins", value.__name__)] = value
    return out


ALLOWED_GLOBALS: dict[tuple[str, str], Any] = _allowed()
"""(module, name) a TAP-Vid pickle may refer to -> the object it loads as."""


class _TapVidUnpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str) -> Any:
        try:
            return ALLOWED_GLOBALS[(module, name)]
        except KeyError:
            raise RefusedGlobal(f"{module}.{name}") from None

    def persistent_load(self, pid: Any) -> Any:
        raise RefusedGlobal(f"a persistent id {str(pid)[:40]!r}")


def _one_line(text: str, limit: int = 200) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[: limit - 1] + "…"


def load_restricted(f: BinaryIO, what: str | Path) -> Any:
    """One pickled object from the open binary file ``f``, with only :data:`ALLOWED_GLOBALS`; ``what``
    names the file in the one-line :class:`~gsdit.errors.InputError` for anything else or bad data."""
    try:
        return _TapVidUnpickler(f).load()
    except RefusedGlobal as exc:
        raise InputError(
            f"{what}: refused to load this pickle: it refers to {_one_line(exc)}, which a TAP-Vid file does "
            "not hold (nothing in it was run)"
        ) from None
    except Exception as exc:  # truncated / corrupt data raise many types
        raise InputError(
            f"cannot read pickled data in {what} ({type(exc).__name__}: {_one_line(exc)})"
        ) from exc


def load_tapvid_pickle(path: str | Path) -> Any:
    """The object stored in the TAP-Vid pickle at ``path``, loaded with only :data:`ALLOWED_GLOBALS`.

    A missing, unreadable, truncated or corrupt file, or one that names anything else, raises
    :class:`~gsdit.errors.InputError` in one line naming the file; nothing it names is called.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"TAP-Vid pickle not found: {p}")
    try:
        f = open(p, "rb")  # noqa: SIM115 (closed below; open errors get their own message)
    except OSError as exc:
        raise InputError(f"cannot read TAP-Vid pickle {p} ({type(exc).__name__}: {_one_line(exc)})") from exc
    with f:
        return load_restricted(f, f"TAP-Vid pickle {p}")
