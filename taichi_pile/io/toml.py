"""TOML files: reading with the standard library's tomllib, writing with tomli-w, atomically.

Generic: knows nothing of the project's types, so that the configuration (a lower layer than
the run directories) can use it.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

import tomli_w

from .atomic import write_text_atomic


def read_toml(path: str | Path, what: str, error: type[Exception]) -> dict[str, Any]:
    """The tables of a TOML file; a missing or malformed file raises `error` naming it."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise error(f"{path}: no such {what}") from None
    except IsADirectoryError:
        raise error(f"{path}: is a directory, not a {what}") from None
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: not valid TOML ({exc})") from None
    except UnicodeDecodeError as exc:  # tomllib decodes the bytes itself
        raise error(f"{path}: not UTF-8 text, as a TOML file must be (byte {exc.start}: {exc.reason})") from None
    except OSError as exc:
        raise error(f"{path}: cannot read the {what} ({exc.strerror or exc})") from None


def _without_none(data: dict[str, Any]) -> dict[str, Any]:
    """TOML has no null: an unset value (e.g. a floor field that follows the discs') is left out."""
    return {k: _without_none(v) if isinstance(v, dict) else v for k, v in data.items() if v is not None}


def write_toml(data: dict[str, Any], path: str | Path | None = None) -> str:
    """`data` as TOML text, also written atomically to `path` if given."""
    text = tomli_w.dumps(_without_none(data))
    if path is not None:
        write_text_atomic(Path(path), text)
    return text
