"""Checks at the boundary: what a user hands the toolkit is refused before any work, in one line.

Every file the toolkit reads from a user (scene, problem, domain, observation,
sidecar, mesh, dataset shard) goes through ``regular_file``: it must be a
regular file (a FIFO would block forever, a device file never ends) under a
size cap. Text is decoded here with an error that names the file. Numbers
from files and flags go through ``finite_number``: booleans, NaN and
infinities are refused, and bounds are named in the message. Values quoted in
an error are shortened (``short``), so a hostile value cannot blow up the
message itself.
"""

from __future__ import annotations

import json
import math
import os
import reprlib
import stat
from pathlib import Path
from typing import Any

KIB, MIB = 1024, 1024 * 1024
MAX_TEXT_BYTES = 4 * MIB  # scene YAML, PDDL, JSON sidecars and configs
MAX_MESH_BYTES = 64 * MIB
MAX_OBSERVATION_BYTES = 1024 * MIB
QUOTE_CHARS = 40  # a value quoted in an error message is cut to about this many characters


class InputError(ValueError):
    """Bad input from a user; the message names the file, the field and the value."""


_repr = reprlib.Repr()
_repr.maxstring = QUOTE_CHARS
_repr.maxother = QUOTE_CHARS
_repr.maxlist = _repr.maxtuple = _repr.maxdict = _repr.maxset = 6
_repr.maxlevel = 3


def short(value: Any) -> str:
    """``repr(value)`` cut to a few dozen characters (nested or aliased structures are not expanded)."""
    text = _repr.repr(value)
    return text if len(text) <= 2 * QUOTE_CHARS else text[: 2 * QUOTE_CHARS - 3] + "..."


def regular_file(path: str | Path, what: str, max_bytes: int = MAX_TEXT_BYTES) -> Path:
    """``path`` if it is an existing regular file of at most ``max_bytes``; stat only, so a FIFO never blocks."""
    path = Path(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise InputError(f"{path}: cannot read {what} (no such file)") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read {what} ({exc.strerror})") from None
    if stat.S_ISDIR(st.st_mode):
        raise InputError(f"{path}: is a folder, expected a {what}")
    if not stat.S_ISREG(st.st_mode):
        raise InputError(f"{path}: not a regular file (a pipe, socket or device); expected a {what}")
    if st.st_size > max_bytes:
        raise InputError(f"{path}: {what} of {st.st_size / MIB:.1f} MiB is over the {max_bytes / MIB:.0f} MiB limit")
    return path


def read_bytes(path: str | Path, what: str, max_bytes: int = MAX_TEXT_BYTES) -> bytes:
    path = regular_file(path, what, max_bytes)
    try:
        with open(path, "rb") as f:
            data = f.read(max_bytes + 1)  # bounded even if the file grew after the check
    except OSError as exc:
        raise InputError(f"{path}: cannot read {what} ({exc.strerror})") from None
    if len(data) > max_bytes:
        raise InputError(f"{path}: {what} is over the {max_bytes / MIB:.0f} MiB limit")
    return data


def read_text(path: str | Path, what: str, max_bytes: int = MAX_TEXT_BYTES) -> str:
    """The file decoded as UTF-8; a binary file is named, with the byte offset where decoding failed."""
    data = read_bytes(path, what, max_bytes)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise InputError(f"{path}:{line}: not a UTF-8 text {what} (undecodable byte at offset {exc.start})") from None
    if "\x00" in text:
        line = text[: text.index("\x00")].count("\n") + 1
        raise InputError(f"{path}:{line}: not a text {what} (contains a NUL byte)")
    return text


def read_json_object(path: str | Path, what: str, missing: str | None = None, max_bytes: int = MAX_TEXT_BYTES) -> dict[str, Any]:
    """A JSON file whose top level is an object; a syntax error names the file and line; ``missing``: the error when it is absent."""
    path = Path(path)
    if missing is not None and not path.exists():
        raise InputError(missing)
    try:
        doc = json.loads(read_text(path, what, max_bytes))
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}:{exc.lineno}: invalid JSON in the {what} ({exc.msg})") from None
    if not isinstance(doc, dict):
        raise InputError(f"{path}: the {what} must be a JSON object, got {type(doc).__name__}")
    return doc


def finite_number(value: Any, what: str, lo: float | None = None, hi: float | None = None,
                  lo_open: bool = False, hi_open: bool = False) -> float:
    """``value`` as a float if it is a real, finite number within the bounds; else an error naming ``what``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{what} must be a number, got {short(value)}")
    v = float(value)
    if not math.isfinite(v):
        raise InputError(f"{what} must be finite, got {short(value)}")
    low_bad = lo is not None and (v <= lo if lo_open else v < lo)
    high_bad = hi is not None and (v >= hi if hi_open else v > hi)
    if low_bad or high_bad:
        raise InputError(f"{what} must lie in {_interval(lo, hi, lo_open, hi_open)}, got {v:g}")
    return v


def _interval(lo: float | None, hi: float | None, lo_open: bool, hi_open: bool) -> str:
    left = "(-inf" if lo is None else ("(" if lo_open else "[") + f"{lo:g}"
    right = "inf)" if hi is None else f"{hi:g}" + (")" if hi_open else "]")
    return f"{left}, {right}"


def output_file(path: str | Path, what: str) -> Path:
    """A file the command will write: its folder must exist and be writable, and it must not be a folder.

    Checked before any work, so a run never fails at its end for want of a place to write.
    """
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{path}: is a folder; {what} needs a file name")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(f"{path}: folder {parent} does not exist (for {what})")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"{path}: folder {parent} is not writable (for {what})")
    if path.exists() and not os.access(path, os.W_OK):
        raise InputError(f"{path}: exists and is not writable (for {what})")
    return path


def output_folder(path: str | Path, what: str) -> Path:
    """A folder the command will create or write into: not a file, under a writable existing ancestor."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise InputError(f"{path}: is a file; {what} needs a folder")
    probe = path
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir() or not os.access(probe, os.W_OK | os.X_OK):
        raise InputError(f"{path}: {probe} is not a writable folder (for {what})")
    return path
