"""Atomic result writing: a file appears complete or not at all (write to a temporary file, then rename)."""

from __future__ import annotations

import os
import tempfile
import tomllib
from contextlib import contextmanager
from pathlib import Path

from boompump.errors import InputError


def _tmp_for(path: Path):
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
    os.fchmod(fd, 0o644)
    return fd, Path(tmp)


def atomic_write_text(path, text: str) -> None:
    path = Path(path)
    try:
        fd, tmp = _tmp_for(path)
    except OSError as exc:
        raise InputError(f"output {str(path)!r}: cannot write ({exc.strerror})") from None
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def atomic_save_figure(fig, path) -> None:
    """Save a matplotlib figure atomically (format from the file's extension)."""
    path = Path(path)
    fmt = path.suffix.lstrip(".").lower() or "png"
    try:
        fd, tmp = _tmp_for(path)
    except OSError as exc:
        raise InputError(f"--plot {str(path)!r}: cannot write ({exc.strerror})") from None
    try:
        with os.fdopen(fd, "wb") as f:
            fig.savefig(f, format=fmt, dpi=130)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def read_toml(path: Path, option: str, what: str, hint: str = "") -> tuple[str, dict]:
    """Text and parsed data of a TOML input file; any failure is one `InputError` line naming the option."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{option}: no such {what} {str(path)!r}{hint}") from None
    except OSError as exc:
        raise InputError(f"{option}: cannot read {str(path)!r}: {exc.strerror}") from None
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
