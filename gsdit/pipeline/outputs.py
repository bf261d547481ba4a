"""Output folders that never lose a user's file.

An output folder of ``gsdit render``/``generate``/``demo`` is written whole in a hidden ``.NAME.*.partial``
folder beside it and moved into place at the end. Its manifest (``summary.json``) lists every file gsdit
wrote there (``"files"``), which decides what a later run into the same ``--out`` may do:

- no folder, or an empty one: the new output is moved into place;
- a gsdit output holding only the files its manifest lists: it is replaced whole;
- a folder holding any other file (one the user put there, or a folder gsdit never wrote): refused, unless
  ``--overwrite``; with it gsdit's files are replaced one by one (each atomically) and **every other file
  stays**; a user's file whose name gsdit would write is still refused;
- an ``--out`` that contains an input, or lies inside an input folder: always refused.

The hidden folder is named as :mod:`gsdit.io.atomic` names its temporaries (with the writer's process id):
a run that was killed (SIGKILL, power loss) leaves it behind, and the next run into the same ``--out``
removes it by that module's rule (SIGTERM, SIGHUP and Ctrl-C clean up at once).
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path

from gsdit.errors import InputError
from gsdit.io.atomic import atomic_path, recover_old, sweep_leftovers, temp_prefix
from gsdit.io.outputs import check_writable_dir
from gsdit.utils.signals import live_temporary

__all__ = [
    "MANIFEST",
    "manifest_files",
    "foreign_files",
    "check_output_dir",
    "output_dir",
    "list_files",
    "record_outputs",
]

MANIFEST = "summary.json"
# Files of the manifests written before the manifest listed its files (gsdit 0.1).
_LEGACY_TOP = ("input.mp4", "contact_sheet.png", "cameras.png", "field.npz", "field_t0.ply")
_LEGACY_CAMERA = ("guidance.mp4", "mask.mp4", "trajectory.json", "generated.mp4")


def list_files(root: Path) -> list[str]:
    """Every regular file below ``root`` as a sorted list of POSIX paths relative to it."""
    root = Path(root)
    return sorted(p.relative_to(root).as_posix() for p in root.rglob("*") if p.is_file() or p.is_symlink())


def manifest_files(out_dir: Path) -> set[str] | None:
    """The files gsdit's manifest in ``out_dir`` says it wrote, or None if ``out_dir`` is no gsdit output."""
    path = Path(out_dir) / MANIFEST
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(doc, dict) or doc.get("tool") != "gsdit":
        return None
    if isinstance(doc.get("files"), list):
        files = {str(f) for f in doc["files"]}
    else:
        files = set(_LEGACY_TOP) | {"generated_contact_sheet.png"}
        for cam in doc.get("cameras", []):
            if isinstance(cam, dict) and isinstance(cam.get("folder"), str):
                files |= {f"{cam['folder']}/{name}" for name in _LEGACY_CAMERA}
    return files | {MANIFEST}


def foreign_files(out_dir: Path) -> list[str]:
    """Files in ``out_dir`` that gsdit did not write (by its manifest; all of them without one)."""
    known = manifest_files(out_dir) or set()
    return [f for f in list_files(out_dir) if f not in known]


def _inside(child: Path, parent: Path) -> bool:
    return child == parent or parent in child.parents


def check_output_dir(
    out_dir: Path, overwrite: bool, inputs: Iterable[Path] = (), flag: str = "--out"
) -> None:
    """Refuse, before any work, every output folder that a run could not write without losing a file."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(f"{flag} {out_dir} exists and is not a folder")
    real_out = out_dir.resolve()
    for inp in inputs:
        real_in = Path(inp).resolve()
        if _inside(real_in, real_out):
            raise InputError(f"{flag} {out_dir} contains the input {inp}: choose another output folder")
        if Path(inp).is_dir() and _inside(real_out, real_in):
            raise InputError(
                f"{flag} {out_dir} lies inside the input folder {inp}: choose another output folder"
            )
    check_writable_dir(out_dir, flag)
    if not out_dir.is_dir() or not any(out_dir.iterdir()):
        return
    foreign = foreign_files(out_dir)
    if foreign and not overwrite:
        what = (
            "is a folder not written by gsdit"
            if manifest_files(out_dir) is None
            else "holds files gsdit did not write"
        )
        raise InputError(
            f"{flag} {out_dir} {what} ({len(foreign)} file(s), e.g. {foreign[0]}): pass --overwrite "
            "to replace only gsdit's files and keep yours, or choose another folder"
        )


@contextlib.contextmanager
def output_dir(out_dir: Path, overwrite: bool = False) -> Iterator[Path]:
    """Yield a hidden temporary folder beside ``out_dir``; put its files in place only if the block succeeds
    (by the rules of this module's docstring)."""
    out_dir = Path(out_dir)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    sweep_leftovers(out_dir.parent, out_dir.name, ".partial")  # of killed runs (gsdit.io.atomic's rule)
    recover_old(out_dir, out_dir.with_name(f".{out_dir.name}.old"))
    tmp = Path(tempfile.mkdtemp(prefix=temp_prefix(out_dir.name), suffix=".partial", dir=out_dir.parent))
    try:
        with live_temporary(tmp):
            yield tmp
            os.chmod(tmp, 0o777 & ~_umask())
            _commit(tmp, out_dir, overwrite)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _commit(tmp: Path, out_dir: Path, overwrite: bool) -> None:
    if not out_dir.exists():
        os.replace(tmp, out_dir)
        return
    if not any(out_dir.iterdir()):
        out_dir.rmdir()
        os.replace(tmp, out_dir)
        return
    known = manifest_files(out_dir) or set()
    foreign = [f for f in list_files(out_dir) if f not in known]
    if not foreign:  # a gsdit output: replace it whole
        old = out_dir.with_name(f".{out_dir.name}.old")
        shutil.rmtree(old, ignore_errors=True)
        os.replace(out_dir, old)
        os.replace(tmp, out_dir)
        shutil.rmtree(old, ignore_errors=True)
        return
    if not overwrite:  # the folder changed since check_output_dir
        raise InputError(
            f"--out {out_dir} now holds files gsdit did not write (e.g. {foreign[0]}); nothing written"
        )
    new = list_files(tmp)
    clash = sorted(set(new) & set(foreign))
    if clash:
        raise InputError(f"--out {out_dir}: gsdit would replace your file {clash[0]}; choose another folder")
    for rel in new:  # gsdit's files, one by one; the user's files stay
        dest = out_dir / rel
        dest.parent.mkdir(parents=True, exist_ok=True)
        os.replace(tmp / rel, dest)
    for rel in sorted(known - set(new)):  # gsdit's own files of the earlier run
        (out_dir / rel).unlink(missing_ok=True)


def record_outputs(out_dir: Path, files: Iterable[str], extra: dict | None = None) -> None:
    """Add files written into an existing gsdit output folder after the fact to its manifest, and the
    top-level entries of ``extra`` (e.g. ``"generate"``; JSON-serialisable) to the manifest itself."""
    path = Path(out_dir) / MANIFEST
    doc = json.loads(path.read_text())
    doc.update(extra or {})
    doc["files"] = sorted(set(doc.get("files", [])) | set(files))
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(doc, indent=2))
