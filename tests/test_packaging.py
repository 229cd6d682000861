"""The wheel works outside the repository: it carries the shipped policies, their networks and the webmail app,
and `webagent run "Forward Bob's message to Alice"` succeeds from an empty folder of a venv it was installed into."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import tomllib
import zipfile
from pathlib import Path

import pytest

from tests.conftest import requires_chromium

ROOT = Path(__file__).parents[1]
# What the build reads; the copy is built instead of the checkout so the build writes no build/ or egg-info into
# it and shows that nothing else of the repository is needed.
BUILD_INPUTS = ("pyproject.toml", "README.md", "webagent", "policies", "models", "examples/webmail")
SHIPPED_APP = {"index.html", "app.js", "data.js", "style.css", "task.json", "forward.json"}


def test_the_package_list_names_every_package_of_the_source_tree() -> None:
    """pyproject.toml lists packages by hand (a mapped package cannot be found): a new one must be added there."""
    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["setuptools"]
    in_tree = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "webagent").rglob("__init__.py")}
    assert set(config["packages"]) == in_tree | {"webagent._shipped"}
    assert config["package-dir"] == {"webagent._shipped": "."}
    # webagent._shipped is the repository root: a module there would be shipped as webagent/_shipped/NAME.py.
    assert not sorted(ROOT.glob("*.py"))


def _build_wheel(tmp: Path) -> Path:
    source = tmp / "source"
    for name in BUILD_INPUTS:
        (source / name).parent.mkdir(parents=True, exist_ok=True)
        if (ROOT / name).is_dir():  # examples/webmail whole: its demos and record_demos.py must stay out
            shutil.copytree(ROOT / name, source / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy2(ROOT / name, source / name)
    # No build isolation: the build uses this environment's setuptools instead of downloading one.
    subprocess.run([sys.executable, "-m", "pip", "wheel", str(source), "--no-deps", "--no-build-isolation",
                    "-w", str(tmp / "dist")], check=True, capture_output=True, text=True, timeout=300)
    (wheel,) = (tmp / "dist").glob("webagent-*.whl")
    return wheel


def _venv_with(wheel: Path, tmp: Path) -> Path:
    """A fresh venv holding webagent from the wheel only; its dependencies come from this environment's
    site-packages by a .pth (added after the install, so pip sees no webagent there; lines of a .pth only extend
    sys.path, so the checkout's editable-install hook in those folders is never run)."""
    venv = tmp / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    python = venv / "bin" / "python"
    subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps", "--no-index",
                    str(wheel)], check=True, capture_output=True, text=True, timeout=300)
    purelib = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                             check=True, capture_output=True, text=True).stdout.strip()
    deps = dict.fromkeys([sysconfig.get_path("purelib"), sysconfig.get_path("platlib")])
    (Path(purelib) / "webagent-test-deps.pth").write_text("\n".join(deps) + "\n", encoding="utf-8")
    return venv


@pytest.mark.slow
@pytest.mark.browser
@requires_chromium
def test_the_installed_wheel_runs_the_default_job_from_an_empty_folder(tmp_path: Path) -> None:
    wheel = _build_wheel(tmp_path)
    names = zipfile.ZipFile(wheel).namelist()
    shipped = {n.removeprefix("webagent/_shipped/") for n in names if n.startswith("webagent/_shipped/")}
    assert {f"examples/webmail/{f}" for f in SHIPPED_APP} | {"policies/webmail.json", "models/webmail.onnx",
                                                            "policies/todomvc.json", "models/todomvc.onnx"} <= shipped
    assert not any(n.endswith(".py") or "/demos/" in n for n in shipped), shipped  # what a run needs, no more

    venv = _venv_with(wheel, tmp_path)
    empty = tmp_path / "empty"
    empty.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "WEBAGENT_POLICY_PATH")}
    env["XDG_DATA_HOME"] = str(tmp_path / "xdg")  # no user policies: the packaged one must be found

    def in_venv(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(args, cwd=empty, env=env, capture_output=True, text=True, timeout=180)

    where = in_venv(str(venv / "bin" / "python"), "-c", "import webagent; print(webagent.__file__)").stdout.strip()
    assert Path(where).is_relative_to(venv) and not Path(where).is_relative_to(ROOT), where

    done = in_venv(str(venv / "bin" / "webagent"), "run", "Forward Bob's message to Alice")
    assert done.returncode == 0, done.stdout + done.stderr
    assert "policy webmail" in done.stdout
    assert "success after" in done.stdout and "forwarded Bob's message to Alice" in done.stdout

    listed = json.loads(in_venv(str(venv / "bin" / "webagent"), "policies", "--json").stdout)
    webmail = next(p for p in listed["policies"] if p["name"] == "webmail")
    assert webmail["source"] == "packaged" and Path(webmail["path"]).is_relative_to(venv)
    assert sorted(os.listdir(empty)) == []  # the run wrote nothing into the folder it was started from
