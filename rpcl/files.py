"""Files written whole or not at all: the one atomic write every result file goes through."""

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
