"""Finding the clips of a SOURCE: a folder, a glob, a JSONL/CSV manifest, or WebDataset tar shards.

Each clip becomes one *item*, a JSON-able dict (it travels to Ray workers as a string)::

    {"name": "camel",              # the pair's folder name (unique, a plain name, not starting with ".")
     "video": "/data/camel.mp4",   # a video file or a folder of frames; for a shard: the member name
     "depth": "/data/camel.depth.npy" | None,   # .npy/.npz [T,H,W] metres or a folder of 16-bit PNGs
     "poses": None | "...",        # camera-to-world [T,4,4] (.npy / .txt); checked against the clip
     "caption": "a camel walks",   # the prompt (may be empty)
     "tar": None | "/data/shard-0003.tar",      # WebDataset shard holding video/depth/poses
     "members": None | {"video": [offset, size], ...},   # where those members' bytes are in the shard
     "inputs": "9f2c..."}          # fingerprint of the input files (sizes, times): a changed file is redone

SOURCE forms:

- **folder**: ``NAME/`` sub-folders holding ``video.<ext>`` (or ``frames/``), optionally ``depth.npz`` |
  ``depth.npy`` | ``depth/`` (PNGs), ``caption.txt``, ``poses.npy`` | ``poses.txt`` (the layout of ``gsdit dit
  pairs --clips``); and/or video files ``NAME.<ext>`` with sidecars ``NAME.depth.npy|npz``, ``NAME.txt``
  (caption), ``NAME.poses.npy|txt``. A folder of ``*.tar`` files (and nothing else) is read as shards.
- **glob**: ``'clips/*.mp4'`` (videos with sidecars as above) or ``'shards/*.tar'``; WebDataset's brace
  ranges work too: ``'shards/train-{000..127}.tar'``.
- **manifest** ``.jsonl`` (one object per line) or ``.csv`` (a header row): columns ``path`` (required),
  ``caption``, ``depth``, ``poses``, ``name``; relative paths are relative to the manifest's folder.
- **shards** ``.tar`` (``.tar.gz`` works, slower): WebDataset samples, i.e. members grouped by key (the
  member path up to the first dot of its file name): ``KEY.mp4`` (any video extension), ``KEY.depth.npy`` |
  ``KEY.depth.npz``, ``KEY.txt`` | ``KEY.caption.txt`` | ``KEY.json`` (``{"caption": ...}``),
  ``KEY.poses.npy``. Read with the standard ``tarfile`` module; nothing is unpickled. The clip's name is the
  key with ``/`` replaced by ``_``.

Corpus-level problems (SOURCE missing, no clips, an unreadable manifest or shard, duplicate names) are an
:class:`~gsdit.errors.InputError` before any work; a missing or broken file of one clip is that clip's
failure (``failures.jsonl``), found by its stage.
"""

from __future__ import annotations

import csv
import glob
import hashlib
import json
import re
import tarfile
from pathlib import Path

from gsdit.errors import InputError
from gsdit.io.video import VIDEO_EXTENSIONS
from gsdit.utils.names import safe_name

__all__ = ["discover", "expand_braces", "is_glob"]

_DEPTH_FILES = ("depth.npz", "depth.npy", "depth")
_POSE_FILES = ("poses.npy", "poses.txt")
_VIDEO_EXT = tuple(e.lstrip(".") for e in VIDEO_EXTENSIONS)
_GENERIC = ("video", "clip", "frames", "rgb", "images")


def is_glob(text: str) -> bool:
    return any(c in text for c in "*?[") or re.search(r"\{[^{}]*(\.\.|,)[^{}]*\}", text) is not None


def expand_braces(text: str) -> list[str]:
    """WebDataset brace patterns: ``a-{000..003}.tar`` → a-000.tar … a-003.tar; ``{x,y}`` → x, y."""
    m = re.search(r"\{([^{}]*)\}", text)
    if m is None:
        return [text]
    body, head, tail = m.group(1), text[: m.start()], text[m.end() :]
    r = re.fullmatch(r"(\d+)\.\.(\d+)", body)
    if r:
        lo, hi = int(r.group(1)), int(r.group(2))
        if hi < lo or hi - lo > 1_000_000:
            raise InputError(f"SOURCE {text}: bad brace range {{{body}}}")
        width = len(r.group(1))
        parts = [f"{i:0{width}d}" for i in range(lo, hi + 1)]
    elif "," in body:
        parts = body.split(",")
    else:
        return [head + "{" + body + "}" + s for s in expand_braces(tail)]
    return [head + p + s for p in parts for s in expand_braces(tail)]


def _stamp(paths: list[Path | None], extra: str = "") -> str:
    """Fingerprint of input files: each one's size and modification time (folders: their entries')."""
    h = hashlib.sha1(extra.encode())
    for p in paths:
        if p is None:
            h.update(b"-")
            continue
        try:
            if p.is_dir():
                for q in sorted(p.iterdir()):
                    s = q.stat()
                    h.update(f"{q.name}:{s.st_size}:{s.st_mtime_ns};".encode())
            else:
                s = p.stat()
                h.update(f"{p}:{s.st_size}:{s.st_mtime_ns};".encode())
        except OSError:
            h.update(f"{p}:missing;".encode())
    return h.hexdigest()[:16]


def _item(name: str, video: Path, depth: Path | None, poses: Path | None, caption: str) -> dict:
    video = video.absolute()  # workers may run elsewhere (another folder, another node)
    depth = None if depth is None else depth.absolute()
    poses = None if poses is None else poses.absolute()
    return {
        "name": name,
        "video": str(video),
        "depth": None if depth is None else str(depth),
        "poses": None if poses is None else str(poses),
        "caption": caption,
        "tar": None,
        "members": None,
        "inputs": _stamp([video, depth, poses], caption),
    }


def _first(folder: Path, names) -> Path | None:
    return next((folder / n for n in names if (folder / n).exists()), None)


def _read_caption(path: Path | None) -> str:
    if path is None or not path.is_file():
        return ""
    try:
        return path.read_text(errors="replace").strip()
    except OSError as e:
        raise InputError(f"cannot read caption {path}: {e.strerror or e}") from None


def _clip_folder(d: Path) -> dict | None:
    """``NAME/`` with ``video.<ext>`` or ``frames/`` (None when it holds neither)."""
    video = next((d / f"video.{e}" for e in _VIDEO_EXT if (d / f"video.{e}").is_file()), None)
    if video is None and (d / "frames").is_dir():
        video = d / "frames"
    if video is None:
        return None
    depth, poses = _first(d, _DEPTH_FILES), _first(d, _POSE_FILES)
    return _item(d.name, video, depth, poses, _read_caption(d / "caption.txt"))


def _video_file(f: Path) -> dict:
    """``NAME.<ext>`` with its sidecars ``NAME.depth.npy|npz``, ``NAME.txt``, ``NAME.poses.npy|txt``."""
    stem, d = f.stem, f.parent
    depth = _first(d, [f"{stem}.depth.npz", f"{stem}.depth.npy", f"{stem}.depth"])
    poses = _first(d, [f"{stem}.poses.npy", f"{stem}.poses.txt"])
    return _item(stem, f, depth, poses, _read_caption(d / f"{stem}.txt"))


def _is_video(p: Path) -> bool:
    return p.is_file() and p.suffix.lower() in VIDEO_EXTENSIONS


def _is_tar(p: Path) -> bool:
    return p.is_file() and (p.name.endswith(".tar") or p.name.endswith(".tar.gz") or p.name.endswith(".tgz"))


def _from_folder(root: Path) -> list[dict]:
    entries = sorted(root.iterdir())
    tars = [p for p in entries if _is_tar(p)]
    items = []
    for p in entries:
        if p.name.startswith("."):
            continue
        if p.is_dir():
            it = _clip_folder(p)
            if it is not None:
                items.append(it)
        elif _is_video(p):
            items.append(_video_file(p))
    if not items and tars:
        return _from_shards(tars)
    return items


def _from_glob(pattern: str) -> list[dict]:
    paths = sorted({Path(p) for pat in expand_braces(pattern) for p in glob.glob(pat)})
    if not paths:
        raise InputError(f"SOURCE {pattern}: no file matches")
    tars = [p for p in paths if _is_tar(p)]
    if tars and len(tars) == len(paths):
        return _from_shards(tars)
    items = []
    for p in paths:
        if p.is_dir():
            it = _clip_folder(p)
            if it is not None:
                items.append(it)
        elif _is_video(p):
            items.append(_video_file(p))
    return items


def _manifest_rows(path: Path) -> list[tuple[int, dict]]:
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(f"cannot read manifest {path}: {getattr(e, 'strerror', None) or e}") from None
    rows = []
    if path.suffix.lower() == ".csv":
        reader = csv.DictReader(text.splitlines())
        if reader.fieldnames is None or "path" not in [f.strip() for f in reader.fieldnames]:
            raise InputError(f"manifest {path}: the header row needs a 'path' column")
        for i, row in enumerate(reader, start=2):
            rows.append((i, {k.strip(): (v or "").strip() for k, v in row.items() if k is not None}))
        return rows
    for i, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except json.JSONDecodeError as e:
            raise InputError(f"manifest {path} line {i}: not JSON ({e.msg})") from None
        if not isinstance(row, dict):
            raise InputError(f"manifest {path} line {i}: expected an object, got {type(row).__name__}")
        rows.append((i, row))
    return rows


def _from_manifest(path: Path) -> list[dict]:
    base = path.parent
    items = []
    for line, row in _manifest_rows(path):
        where = f"manifest {path.name} line {line}"
        for key in ("path", "caption", "depth", "poses", "name"):
            if row.get(key) is not None and not isinstance(row[key], str):
                raise InputError(f"{where}: {key!r} must be a string, got {row[key]!r}")
        if not row.get("path"):
            raise InputError(f"{where}: no 'path'")

        def rel(v):
            return None if not v else (Path(v) if Path(v).is_absolute() else base / v)

        video = rel(row["path"])
        name = row.get("name") or (video.parent.name if video.stem.lower() in _GENERIC else video.stem)
        items.append(
            _item(name, video, rel(row.get("depth")), rel(row.get("poses")), row.get("caption") or "")
        )
    return items


def _member_role(ext: str) -> str | None:
    ext = ext.lower()
    if ext in _VIDEO_EXT:
        return "video"
    if ext in ("depth.npy", "depth.npz"):
        return "depth"
    if ext in ("poses.npy", "poses.txt"):
        return "poses"
    if ext in ("txt", "caption", "caption.txt"):
        return "caption"
    if ext == "json":
        return "json"
    return None


def _from_shards(shards: list[Path]) -> list[dict]:
    items = []
    for shard in shards:
        try:
            with tarfile.open(shard, "r:*") as tf:
                samples: dict[str, dict] = {}
                for m in tf:
                    if not m.isfile():
                        continue
                    folder, _, base = m.name.rpartition("/")
                    key_base, dot, ext = base.partition(".")
                    role = _member_role(ext) if dot else None
                    if role is None:
                        continue
                    key = f"{folder}/{key_base}" if folder else key_base
                    samples.setdefault(key, {})[role] = m
                for key, roles in samples.items():
                    if "video" not in roles:
                        continue
                    caption = ""
                    if "caption" in roles:
                        caption = tf.extractfile(roles["caption"]).read().decode("utf-8", "replace").strip()
                    elif "json" in roles:
                        try:
                            meta = json.loads(tf.extractfile(roles["json"]).read())
                        except (json.JSONDecodeError, UnicodeDecodeError):
                            meta = {}
                        if isinstance(meta, dict) and isinstance(meta.get("caption"), str):
                            caption = meta["caption"].strip()
                    picked = {r: roles[r] for r in ("video", "depth", "poses") if r in roles}
                    stamp = ";".join(f"{r}:{m.name}:{m.size}" for r, m in picked.items())
                    items.append(
                        {
                            "name": key.replace("/", "_"),
                            "video": picked["video"].name,
                            "depth": picked["depth"].name if "depth" in picked else None,
                            "poses": picked["poses"].name if "poses" in picked else None,
                            "caption": caption,
                            "tar": str(shard.absolute()),
                            "members": {r: [m.offset_data, m.size] for r, m in picked.items()},
                            "inputs": _stamp([shard], stamp + caption),
                        }
                    )
        except tarfile.ReadError:
            raise InputError(f"cannot read shard {shard}: not a (readable) tar file") from None
        except (tarfile.TarError, OSError, EOFError) as e:
            reason = getattr(e, "strerror", None) or (str(e).splitlines()[0] if str(e) else type(e).__name__)
            raise InputError(f"cannot read shard {shard}: {reason}") from None
    return items


def _check_names(items: list[dict], source: str) -> None:
    seen: dict[str, str] = {}
    for it in items:
        name = safe_name(it["name"], f"clip name in {source}")
        if name.startswith("."):
            raise InputError(f"clip name {name!r} in {source} starts with '.' (such folders are skipped)")
        if name in seen:
            raise InputError(f"two clips named {name!r} in {source}: {seen[name]} and {it['video']}")
        seen[name] = it["video"]


def discover(source: str | Path) -> list[dict]:
    """The clips of ``source`` (module docstring), in a stable order; an InputError if there are none."""
    text = str(source)
    path = Path(text)
    if path.exists():
        if path.is_dir():
            items = _from_folder(path)
        elif path.suffix.lower() in (".jsonl", ".csv"):
            items = _from_manifest(path)
        elif _is_tar(path):
            items = _from_shards([path])
        elif _is_video(path):
            items = [_video_file(path)]
        else:
            raise InputError(f"SOURCE {path}: not a folder, manifest (.jsonl/.csv), shard (.tar) or video")
    elif is_glob(text):
        items = _from_glob(text)
    else:
        raise InputError(f"SOURCE {text} does not exist")
    if not items:
        raise InputError(
            f"SOURCE {text} holds no clips (NAME/video.mp4, NAME.mp4, a manifest's rows or tar samples)"
        )
    _check_names(items, text)
    return items
