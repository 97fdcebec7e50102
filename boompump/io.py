"""Input and output at the edge: input files read as one-line errors (`read_toml`), output locations checked before
any computation (`check_output`), and atomic result writing: a file appears complete or not at all (written to a
temporary file beside it, then renamed), and a failed write is one `OutputError` line. netCDF through xarray:
the engine (`netcdf_engine`: netCDF-4 via h5netcdf or netCDF4, else netCDF-3 via scipy), the CF ``history``
line, the atomic write of a Dataset (`atomic_netcdf`) and the reading back, equal whichever engine wrote it
(`open_netcdf`; `read_netcdf` its plain-dict view)."""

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


def read_text(path: Path, option: str, what: str, hint: str = "") -> str:
    """The text of an input file; missing, a folder, unreadable or not text is one `InputError` line naming the
    option and the file."""
    path = Path(path)
    try:
        if path.is_dir():
            raise InputError(f"{option}: {str(path)!r} is a folder, not a {what}")
        data = path.read_bytes()
    except FileNotFoundError:
        raise InputError(f"{option}: no such {what} {str(path)!r}{hint}") from None
    except OSError as exc:
        raise InputError(f"{option}: cannot read {str(path)!r}: {exc.strerror or exc}") from None
    return decode_text(data, option, path, what)


def read_toml(path: Path, option: str, what: str, hint: str = "") -> tuple[str, dict]:
    """Text and parsed data of a TOML input file (`read_text`); malformed TOML is one `InputError` line too."""
    path = Path(path)
    text = read_text(path, option, what, hint)
    try:
        return text, tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path.name}: malformed TOML: {exc}") from None


# ------------------------------------------------------------------------------------------------ netCDF (xarray)
#: ``BOOMPUMP_NETCDF_ENGINE`` forces the writer: ``h5netcdf`` or ``netcdf4`` (netCDF-4/HDF5), ``scipy`` (netCDF-3).
ENGINE_VARIABLE = "BOOMPUMP_NETCDF_ENGINE"
_ENGINES = ("h5netcdf", "netcdf4", "scipy")


def netcdf_engine(engine: str | None = None) -> str:
    """The xarray engine results are written with: ``engine`` or $BOOMPUMP_NETCDF_ENGINE if given, else netCDF-4
    (HDF5, zlib-compressed) through h5netcdf (with h5py) or netCDF4 when importable, else netCDF-3 through scipy."""
    from importlib.util import find_spec

    engine = engine or os.environ.get(ENGINE_VARIABLE) or None
    if engine is not None:
        if engine not in _ENGINES:
            raise InputError(f"netCDF engine: must be one of {', '.join(_ENGINES)}, got {engine!r}")
        return engine
    if find_spec("h5netcdf") is not None and find_spec("h5py") is not None:
        return "h5netcdf"
    return "netcdf4" if find_spec("netCDF4") is not None else "scipy"


def history(what: str) -> str:
    """A CF ``history`` line: ISO time (UTC), the boompump version and the command line (when run as
    ``boompump ...``) or else ``what`` (the function that wrote the file)."""
    import shlex
    import sys
    from datetime import datetime, timezone

    from boompump._version import __version__

    argv0 = Path(sys.argv[0]) if sys.argv and sys.argv[0] else Path()
    if argv0.name == "boompump" or argv0.parts[-2:] == ("boompump", "__main__.py"):
        what = shlex.join(sys.argv[1:])
    now = datetime.now(timezone.utc).isoformat(timespec="seconds").replace("+00:00", "Z")
    return f"{now} boompump {__version__} {what}"


def tidy_attrs(attrs: dict) -> dict:
    """Attribute values as both engines read them back: text as str, one number as a Python scalar, several as a
    native-endian 1-D array."""
    import numpy as np

    out = {}
    for k, v in attrs.items():
        if isinstance(v, bytes):
            v = v.decode("utf-8")
        elif isinstance(v, (list, tuple, np.ndarray, np.generic)) or isinstance(v, (int, float)):
            a = np.atleast_1d(np.asarray(v))
            if a.dtype.kind in "SUO":
                v = str(a[0]) if a.size == 1 else [str(x) for x in a]
            else:
                a = a.astype(a.dtype.newbyteorder("="))
                v = a[0].item() if a.size == 1 else a
        out[k] = v
    return out


def tidy_dataset(ds):
    """``ds`` with the attributes tidied (`tidy_attrs`), text variables as str arrays, numbers native-endian and
    text dimensions indexed by `_label_index`: the same whichever engine wrote or read it."""
    import numpy as np

    ds.attrs = tidy_attrs(ds.attrs)
    for name in list(ds.variables):
        var = ds.variables[name]
        values = var.values
        if var.dtype.kind in "OS":
            values = np.array([v.decode("utf-8") if isinstance(v, bytes) else str(v) for v in values.ravel()],
                              dtype=str).reshape(values.shape)
        elif var.dtype.byteorder not in "=|":
            values = values.astype(var.dtype.newbyteorder("="))
        new = (var.dims, values, tidy_attrs(var.attrs))
        if name in ds.coords:
            ds = ds.assign_coords({name: new})
        else:
            ds[name] = new
        ds.variables[name].encoding = var.encoding
    for dim in ds.dims:
        if dim in ds.coords and ds[dim].dtype.kind == "U":
            ds = ds.drop_indexes(dim).set_xindex(dim, _label_index())
    return ds


def _label_index():
    """The index of a text dimension (configuration, joint, axis, ...): its labels match exactly, whatever
    ``method=`` a selection asks of the numeric ones, so ``sel(configuration="long-span", frequency=0.4,
    method="nearest")`` works (a pandas index of text cannot do "nearest")."""
    global _LabelIndex
    if _LabelIndex is None:
        from xarray.indexes import PandasIndex

        class LabelIndex(PandasIndex):
            def sel(self, labels, method=None, tolerance=None):
                return super().sel(labels)

        _LabelIndex = LabelIndex
    return _LabelIndex


_LabelIndex = None


def _encoding(ds, engine: str) -> dict:
    """Per variable: no fill value on coordinates, text and flags, NaN on floats (missing samples), a
    ``missing_value`` kept if the variable's encoding has one; zlib level 4 with shuffle on the non-empty numeric
    variables in netCDF-4."""
    enc = {}
    for name, var in ds.variables.items():
        e = {k: v for k, v in var.encoding.items() if k == "missing_value"}
        kind = var.dtype.kind
        e["_FillValue"] = var.dtype.type(float("nan")) if kind == "f" and name not in ds.coords else None
        if engine != "scipy" and kind in "fiu" and var.ndim and var.size:
            e.update(zlib=True, complevel=4, shuffle=True)
        enc[name] = e
    return enc


def atomic_netcdf(ds, path, engine: str | None = None) -> str:
    """Write the xarray Dataset ``ds`` to ``path`` under a temporary name in the same folder (fsynced), renamed
    into place only when complete: on any error the file that was there stays as it was and no temporary file is
    left; an OSError (full disk, permission) is one `OutputError` line. Returns the engine used (`netcdf_engine`)."""
    path = Path(path)
    engine = netcdf_engine(engine)
    tmp = None
    try:
        fd, tmp = _tmp_for(path)
        os.close(fd)
        ds.to_netcdf(tmp, engine=engine, format="NETCDF3_64BIT" if engine == "scipy" else "NETCDF4",
                     encoding=_encoding(ds, engine))
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        raise OutputError(f"cannot write {str(path)!r}: {exc.strerror or exc}") from None
    finally:
        if tmp is not None:
            tmp.unlink(missing_ok=True)
    return engine


def open_netcdf(path):
    """A netCDF file back as an xarray Dataset, loaded into memory and the file closed (`tidy_dataset`); any
    engine's file, no time decoding (times are seconds of simulated time)."""
    import xarray as xr

    path = Path(path)
    if not path.is_file():
        raise InputError(f"no such netCDF file {str(path)!r}")
    try:
        ds = xr.load_dataset(path, decode_times=False, decode_timedelta=False)
    except (OSError, ValueError) as exc:
        raise InputError(f"{path.name}: cannot read as netCDF ({exc})") from None
    return tidy_dataset(ds)


def read_netcdf(path) -> dict:
    """A netCDF file back as {variable: array, 'units': {variable: str}, 'attrs': {name: value}} (copies; every
    variable, coordinates included). The plain-dict view of `open_netcdf`, for scripts written before it."""
    ds = open_netcdf(path)
    out = {name: _copy(var) for name, var in ds.variables.items()}
    out["units"] = {name: var.attrs.get("units", "") for name, var in ds.variables.items()}
    out["attrs"] = dict(ds.attrs)
    return out


def _copy(var):
    import numpy as np

    return np.array(var.values)
