"""``rpcl robots --new NAME DIR``: the template distribution is a robot that passes every
check, ships its model, README and LICENSE in a wheel, and is balanced by the generic lqr."""

from __future__ import annotations

import importlib.util
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from robots import testing
from robots.scaffold import FILES, TEMPLATE


def test_the_template_is_a_robot_that_passes_every_check(tmp_path: Path, run_cli) -> None:
    out = tmp_path / "rpcl-acro-bot"
    rc, stdout, err = run_cli("robots", "--new", "acro-bot", out)
    assert rc == 0, err
    assert "pip install -e" in stdout and "rpcl robots --check acro-bot" in stdout
    task = (out / "rpcl_acro_bot" / "task.py").read_text()
    assert 'name = "acro-bot"' in task and "class AcroBot(MujocoTask)" in task
    assert "${" not in "".join(p.read_text() for p in out.rglob("*") if p.is_file())
    with testing.temporary_distribution(out, tmp_path / "site"):
        testing.check_robot_passes("acro-bot", tmp_path)
        rc, stdout, err = run_cli("eval", "acro-bot", "--policy", "lqr", "--episodes", "10")
        assert rc == 0 and "success rate    100.0 %" in stdout, err
        # the distribution's own test, as pytest would run it there
        spec = importlib.util.spec_from_file_location("t", out / "tests/test_rpcl_acro_bot.py")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        (tmp_path / "own").mkdir()
        module.test_rpcl_acro_bot_passes_every_check(tmp_path / "own")


def test_its_wheel_ships_the_model_the_readme_and_the_licence(tmp_path: Path, run_cli) -> None:
    if shutil.which("pip") is None and importlib.util.find_spec("pip") is None:
        pytest.skip("pip is not installed")
    out = tmp_path / "src"
    assert run_cli("robots", "--new", "wheely", out)[0] == 0
    wheel_cmd = ["pip", "wheel", "-q", "--no-deps", "--no-build-isolation", "--no-index"]
    done = subprocess.run(
        [sys.executable, "-m", *wheel_cmd, str(out), "-w", str(tmp_path / "dist")],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    [wheel] = (tmp_path / "dist").glob("*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    for file in ("model.xml", "README.md", "LICENSE", "task.py"):
        assert f"rpcl_wheely/{file}" in names
    assert all(source in {p.name for p in TEMPLATE.iterdir()} for source in FILES)


def test_new_refuses_a_bad_name_and_a_used_directory(tmp_path: Path, run_cli) -> None:
    rc, _, err = run_cli("robots", "--new", "My_Arm", tmp_path / "a")
    assert rc == 2 and "lower-case letters and digits" in err and not (tmp_path / "a").exists()
    used = tmp_path / "used"
    used.mkdir()
    (used / "keep.txt").write_text("mine")
    rc, _, err = run_cli("robots", "--new", "arm", used)
    assert rc == 2 and "not an empty directory" in err
    assert [p.name for p in used.iterdir()] == ["keep.txt"]
