"""Reading the user's text files (TOML scenarios and parameter files) with one-line errors."""

from __future__ import annotations

from pathlib import Path

from hylos.errors import HylosError


def read_toml_text(path: Path, error: type[HylosError]) -> str:
    """The text of a TOML file, refusing a file that is not UTF-8 (TOML's encoding) or cannot
    be read, with ``error`` naming the file."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise error(f"{str(path)!r}: cannot read it ({exc.strerror or exc})") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(
            f"{str(path)!r}: not UTF-8 text (byte {exc.start} is 0x{data[exc.start]:02x}); a "
            "TOML file must be UTF-8 encoded"
        ) from None
