"""Input and output at the edge: input files read as one-line errors (`read_toml`), output locations checked before
any computation (`check_output`), and atomic result writing: a file appears complete or not at all (written to a
temporary file beside it, then renamed), and a failed write is one `OutputError` line."""

from __future__ import annotations

import os
import tempfile
import tomllib
from contextlib import contextmanager
from pathlib import Path

from boompump.errors import InputError, OutputError


def _tmp_for(path: Path):
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
    os.fchmod(fd, 0o644)
    return fd, Path(tmp)


@contextmanager
def _atomic(path: Path, mode: str):
    """An open temporary file beside ``path``, renamed onto it when the block ends without an error; any OSError
    (full disk, permission) is one `OutputError` line, the temporary file removed and ``path`` as it was."""
    tmp = None
    try:
        fd, tmp = _tmp_for(path)
        with os.fdopen(fd, mode, **({"encoding": "utf-8"} if "b" not in mode else {})) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        raise OutputError(f"cannot write {str(path)!r}: {exc.strerror or exc}") from None
    finally:
        if tmp is not None:
            tmp.unlink(missing_ok=True)


def _first_existing(path: Path) -> Path:
    p = path
    while not os.path.lexists(p) and p != p.parent:
        p = p.parent
    return p


def check_output(path, option: str, kind: str = "file", suffixes: tuple[str, ...] = ()) -> Path:
    """Refuse an output location before any computation: one `InputError` line naming the option.

    ``kind`` "dir": a folder that exists or can be created (its missing parents too); "file": a file whose folder
    exists or can be created, not itself a folder. Refused: a location of the wrong kind, a path under a file, a
    name longer than the file system allows, a folder that cannot be written, and a suffix not in ``suffixes``
    (lower case, with the dot) when given. Nothing is created.
    """
    p = Path(path)
    if str(path) == "" or (kind == "file" and p.name in ("", ".", "..")):
        raise InputError(f"{option}: {str(path)!r} is not a {'file' if kind == 'file' else 'folder'} name")
    if suffixes and p.suffix.lower() not in suffixes:
        raise InputError(f"{option}: {str(path)!r} must end in {' or '.join(suffixes)}")
    full = p.absolute()
    anchor = _first_existing(full)
    try:
        name_max = os.pathconf(anchor if anchor.is_dir() else anchor.parent, "PC_NAME_MAX")
    except (OSError, ValueError):
        name_max = 255
    for part in full.parts:
        if len(os.fsencode(part)) > name_max:
            raise InputError(f"{option}: the name {part[:24]!r}... is longer than the file system allows "
                             f"({name_max} bytes)")
    if anchor == full:  # the location exists
        if kind == "dir" and not full.is_dir():
            raise InputError(f"{option}: {str(path)!r} exists and is not a folder")
        if kind == "file" and full.is_dir():
            raise InputError(f"{option}: {str(path)!r} is a folder, not a file")
        folder = full if kind == "dir" else full.parent
    elif not anchor.is_dir():
        raise InputError(f"{option}: {str(path)!r} lies under {str(anchor)!r}, which is a file, not a folder")
    else:
        folder = anchor  # the missing folders are created there
    if not os.access(folder, os.W_OK | os.X_OK):
        raise InputError(f"{option}: cannot write into {str(folder)!r} (permission denied)")
    return p


def atomic_write_text(path, text: str) -> None:
    """Write a UTF-8 text file atomically (`_atomic`)."""
    with _atomic(Path(path), "w") as f:
        f.write(text)


def atomic_save_figure(fig, path) -> None:
    """Save a matplotlib figure atomically (format from the file's extension)."""
    path = Path(path)
    with _atomic(path, "wb") as f:
        fig.savefig(f, format=path.suffix.lstrip(".").lower() or "png", dpi=130)


_BOMS = ((b"\xef\xbb\xbf", "utf-8-sig"), (b"\xff\xfe\x00\x00", "utf-32"), (b"\x00\x00\xfe\xff", "utf-32"),
         (b"\xff\xfe", "utf-16"), (b"\xfe\xff", "utf-16"))


def decode_text(data: bytes, option: str, path: Path, what: str) -> str:
    """Text of an input file: UTF-8, or UTF-8/16/32 with a byte-order mark (an editor's "Unicode"); anything else
    (binary, Latin-1, UTF-16 without a mark) is one `InputError` line naming the file."""
    for bom, codec in _BOMS:
        if data.startswith(bom):
            try:
                return data.decode(codec)
            except UnicodeDecodeError:
                break
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{option}: {str(path)!r} is not a text {what} in UTF-8 (undecodable byte at offset "
                         f"{exc.start}); save it as UTF-8 TOML") from None
    if "\x00" in text:
        raise InputError(f"{option}: {str(path)!r} is not a text {what} (it holds NUL bytes: binary, or UTF-16 "
                         f"without a byte-order mark); save it as UTF-8 TOML")
    return text


def read_toml(path: Path, option: str, what: str, hint: str = "") -> tuple[str, dict]:
    """Text and parsed data of a TOML input file; any failure is one `InputError` line naming the option and the
    file: missing, a folder, unreadable, not text, malformed TOML."""
    path = Path(path)
    try:
        if path.is_dir():
            raise InputError(f"{option}: {str(path)!r} is a folder, not a {what}")
        data = path.read_bytes()
    except FileNotFoundError:
        raise InputError(f"{option}: no such {what} {str(path)!r}{hint}") from None
    except OSError as exc:
        raise InputError(f"{option}: cannot read {str(path)!r}: {exc.strerror or exc}") from None
    text = decode_text(data, option, path, what)
    try:
        return text, tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path.name}: malformed TOML: {exc}") from None


@contextmanager
def atomic_netcdf(path):
    """A netCDF file (classic, 64-bit offset, scipy's writer) written under a temporary name and renamed into
    place when the block ends without an error; on an error nothing is left behind."""
    from scipy.io import netcdf_file

    path = Path(path)
    fd, tmp = _tmp_for(path)
    os.close(fd)
    try:
        nc = netcdf_file(tmp, "w", version=2)
        yield nc
        nc.flush()
        nc.close()
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def read_netcdf(path) -> dict:
    """A netCDF file back as {variable: array, 'units': {variable: str}, 'attrs': {name: value}} (copies)."""
    from scipy.io import netcdf_file

    def text(v):
        return v.decode() if isinstance(v, bytes) else v

    with netcdf_file(path, "r", mmap=False) as nc:
        out = {name: _copy(var) for name, var in nc.variables.items()}
        out["units"] = {name: text(getattr(var, "units", "")) for name, var in nc.variables.items()}
        out["attrs"] = {k: text(v) for k, v in nc._attributes.items()}
    return out


def _copy(var):
    import numpy as np

    return np.array(var[:])
