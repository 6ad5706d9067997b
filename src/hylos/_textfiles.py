"""Reading the user's text files (scenarios, parameter files, vehicle files, sidecars) as UTF-8,
with one-line errors that name the file."""

from __future__ import annotations

from pathlib import Path

from hylos.errors import HylosError


def read_utf8_text(path: Path, error: type[HylosError], what: str = "file") -> str:
    """The text of ``path``; ``error`` (naming ``what`` and the file) if it cannot be read or is
    not UTF-8 (the encoding of TOML, and of the XML files we read)."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise error(f"{what} {str(path)!r}: cannot read it ({exc.strerror or exc})") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(
            f"{what} {path}: not UTF-8 text (byte 0x{data[exc.start]:02x} at offset "
            f"{exc.start}); save it as UTF-8"
        ) from None


def read_toml_text(path: Path, error: type[HylosError]) -> str:
    """The text of a TOML file (TOML is UTF-8 by definition); see :func:`read_utf8_text`."""
    return read_utf8_text(path, error, "TOML file")
