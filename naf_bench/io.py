"""Writing outputs safely: checked folders and atomic files (no half-written file is ever left)."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np

from naf_bench.errors import NafBenchError


def ensure_writable_dir(path: str | os.PathLike) -> Path:
    """Create ``path`` if needed and check it can be written; a clear error otherwise."""
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise NafBenchError(f"output folder {str(out)!r} exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise NafBenchError(f"cannot create output folder {str(out)!r}: {exc.strerror}") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise NafBenchError(f"output folder {str(out)!r} is not writable")
    return out


def _temporary_file(folder: Path, prefix: str, data: bytes) -> str:
    """A hidden temporary file in ``folder`` holding ``data``, with ordinary permissions; its path. Nothing is left
    behind if writing fails."""
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{prefix}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the file ordinary permissions
    except BaseException:
        os.unlink(tmp)
        raise
    return tmp


def write_stamped_json(folder: Path, prefix: str, started, obj) -> Path:
    """Write ``obj`` as JSON to a new file ``folder/<prefix>_<UTC time of started>.json``, numbered ``_2``, ``_3``...
    if that name is taken (two runs started in the same second); the path written. An existing file is never
    replaced, even by a process that picks the same name at the same instant: the complete file is put in place by
    a hard link, which fails if the name exists."""
    folder = Path(folder)
    stamp = started.strftime("%Y-%m-%dT%H-%M-%SZ")
    tmp = _temporary_file(folder, f"{prefix}_{stamp}", (to_json(obj) + "\n").encode("utf-8"))
    try:
        n = 1
        while True:
            path = folder / (f"{prefix}_{stamp}.json" if n == 1 else f"{prefix}_{stamp}_{n}.json")
            try:
                os.link(tmp, path)
                return path
            except FileExistsError:
                n += 1
            except OSError:  # no hard links on this file system: reserve the name, then move the file onto it
                try:
                    os.close(os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
                except FileExistsError:
                    n += 1
                    continue
                os.replace(tmp, path)
                return path
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and a rename."""
    path = Path(path)
    tmp = _temporary_file(path.parent, path.name, data)
    try:
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _json_default(obj):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.floating,)):
        return float(obj)
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def to_json(obj, indent: int | None = 2) -> str:
    """JSON text of records holding numpy values; keys sorted so output is byte-stable."""
    return json.dumps(obj, indent=indent, sort_keys=True, default=_json_default)


def atomic_write_json(path: str | os.PathLike, obj) -> None:
    atomic_write_bytes(path, (to_json(obj) + "\n").encode("utf-8"))


def atomic_write_png(path: str | os.PathLike, image: np.ndarray) -> None:
    """Write a uint8 (H, W[, 3]) or uint16 (H, W) array as PNG, atomically."""
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(image).save(buf, format="PNG")
    atomic_write_bytes(path, buf.getvalue())
