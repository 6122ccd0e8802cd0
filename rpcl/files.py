"""Files written whole or not at all: the one atomic write every result file goes through,
and the check of an output's place before the work that fills it."""

from __future__ import annotations

from pathlib import Path


def write_atomic(path: str | Path, data: str | bytes, what: str = "") -> None:
    """Write ``data`` to ``path`` through a ``.tmp`` beside it, renamed into place: a reader
    never sees a half-written file, and an earlier file at ``path`` is kept on failure.

    Parameters
    ----------
    path
        The file to write.
    data
        Its whole content: text (UTF-8) or bytes.
    what
        What the file is, for the message (``"checkpoint"``).

    Raises
    ------
    OSError
        One line naming ``path`` (a full disk, a read-only place); no ``.tmp`` is left.
    """
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    try:
        if isinstance(data, str):
            tmp.write_text(data)
        else:
            tmp.write_bytes(data)
        tmp.replace(path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        name = f"{what} {path}" if what else str(path)
        raise OSError(f"cannot write {name}: {exc.strerror or exc}") from None


def check_output_file(path: str | Path, what: str) -> Path:
    """Fail before the work, not after it, when an output cannot be written."""
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{what} {path} is a directory, expected a file name")
    if not path.parent.is_dir():
        raise ValueError(f"{what} {path}: directory {path.parent} does not exist")
    return path
