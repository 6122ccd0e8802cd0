"""``rpcl robots --new NAME DIR``: a new robot's distribution, written from the template.

The template (``robots/template/``) is a complete, working robot: an inverted pendulum on a
hinge over a floor, lit, with its ``pyproject.toml`` (an entry point and package-data that
ships ``model.xml``, ``README.md`` and ``LICENSE``), ``task.py``, ``README.md``, ``LICENSE``
and a test running :mod:`robots.testing` on it. Its names are filled in from ``NAME``:

* ``${name}``: the robot's name (``acrobot``, ``my-arm``), what users type;
* ``${package}``: the Python package (``rpcl_acrobot``, ``rpcl_my_arm``);
* ``${cls}``: the task class and gymnasium stem (``Acrobot``, ``MyArm``).
"""

from __future__ import annotations

import re
from pathlib import Path
from string import Template

from robots.base import RobotError

TEMPLATE = Path(__file__).with_name("template")
NAME = re.compile(r"[a-z][a-z0-9]*(-[a-z0-9]+)*")

# template file -> where it goes in the new distribution (``{package}`` filled in)
FILES = {
    "pyproject.toml.txt": "pyproject.toml",
    "__init__.py.txt": "{package}/__init__.py",
    "task.py.txt": "{package}/task.py",
    "model.xml": "{package}/model.xml",
    "README.md": "{package}/README.md",
    "LICENSE": "{package}/LICENSE",
    "test_robot.py.txt": "tests/test_{package}.py",
}


def names(name: str) -> dict[str, str]:
    """The template's placeholders for robot ``name``.

    Raises
    ------
    RobotError
        ``name`` is not lower-case words of letters and digits joined by hyphens.
    """
    if not NAME.fullmatch(name):
        raise RobotError(
            f"robot name {name!r}: use lower-case letters and digits, words joined by "
            "hyphens, starting with a letter (e.g. acrobot, my-arm)"
        )
    words = name.split("-")
    return {
        "name": name,
        "package": "rpcl_" + "_".join(words),
        "cls": "".join(w.capitalize() for w in words),
    }


def new_robot(name: str, directory: str | Path) -> list[Path]:
    """Write the template distribution of robot ``name`` into ``directory`` (which must not
    exist, or be empty); return the files written.

    Raises
    ------
    RobotError
        A bad name, or a directory that holds files already (nothing is overwritten).
    """
    fill = names(name)
    directory = Path(directory)
    if directory.exists() and (not directory.is_dir() or any(directory.iterdir())):
        raise RobotError(
            f"--new {name} {directory}: {directory} exists and is not an empty directory; "
            "choose a new one (nothing is overwritten)"
        )
    written = []
    for source, target in FILES.items():
        text = Template((TEMPLATE / source).read_text()).substitute(fill)
        path = directory / target.format(**fill)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
        written.append(path)
    return written
