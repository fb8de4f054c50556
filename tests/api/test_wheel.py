"""Packaging: the sdist and wheel build, pass ``twine check``, and the installed wheel runs.

The build copies the files a distribution is made of to a temporary directory and builds
there without an isolated environment (``--no-isolation``: no download, setuptools from the
test extra), so it works offline and leaves the source tree untouched.  The wheel is
installed with ``pip install --no-deps --target`` into a fresh directory, and the command
runs with that directory alone on ``PYTHONPATH`` and the working directory elsewhere;
``PYTHONVERBOSE`` makes Python log the file of every module it imports, which shows that
every ``l1coord`` module came from the wheel.
"""

from __future__ import annotations

import ast
import json
import os
import pathlib
import re
import shutil
import subprocess
import sys
import tarfile
import zipfile

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
DIST_FILES = ("pyproject.toml", "README.md", "LICENSE", "CHANGELOG.md", "MANIFEST.in")


def _source_version() -> str:
    tree = ast.parse((ROOT / "src" / "l1coord" / "__init__.py").read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(
            isinstance(t, ast.Name) and t.id == "__version__" for t in node.targets
        ):
            return ast.literal_eval(node.value)
    raise AssertionError("no __version__ in src/l1coord/__init__.py")


@pytest.fixture(scope="module")
def dist(tmp_path_factory) -> dict[str, pathlib.Path]:
    tmp = tmp_path_factory.mktemp("wheel")
    tree = tmp / "tree"
    tree.mkdir()
    for name in DIST_FILES:
        shutil.copy2(ROOT / name, tree / name)
    shutil.copytree(
        ROOT / "src",
        tree / "src",
        ignore=shutil.ignore_patterns("__pycache__", "*.egg-info", "*.pyc"),
    )
    out = tmp / "dist"
    proc = subprocess.run(
        [sys.executable, "-m", "build", "--no-isolation", "--outdir", str(out), str(tree)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    wheels, sdists = sorted(out.glob("*.whl")), sorted(out.glob("*.tar.gz"))
    assert len(wheels) == 1 and len(sdists) == 1, sorted(out.iterdir())
    return {"tmp": tmp, "wheel": wheels[0], "sdist": sdists[0]}


def test_twine_check_passes(dist):
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "twine",
            "check",
            "--strict",
            str(dist["wheel"]),
            str(dist["sdist"]),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.count("PASSED") == 2, proc.stdout
    assert "WARNING" not in proc.stdout + proc.stderr


def test_distributions_carry_license_version_and_changelog(dist):
    version = _source_version()
    assert dist["wheel"].name == f"l1coord-{version}-py3-none-any.whl"
    with zipfile.ZipFile(dist["wheel"]) as whl:
        names = whl.namelist()
        meta = whl.read(f"l1coord-{version}.dist-info/METADATA").decode()
        license_text = whl.read(f"l1coord-{version}.dist-info/licenses/LICENSE").decode()
    assert "l1coord/py.typed" in names  # PEP 561: the package ships its type hints
    # every package of the source tree is in the wheel (subpackages included)
    packages = {
        str(d.relative_to(ROOT / "src")).replace(os.sep, "/")
        for d in (ROOT / "src" / "l1coord").rglob("*")
        if (d / "__init__.py").is_file() and "__pycache__" not in d.parts
    } | {"l1coord"}
    assert {f"{pkg}/__init__.py" for pkg in packages} <= set(names), sorted(packages)
    assert re.search(r"^License-Expression: BSD-3-Clause$", meta, re.M)
    assert re.search(r"^License-File: LICENSE$", meta, re.M)
    assert re.search(rf"^Version: {re.escape(version)}$", meta, re.M)
    assert not re.search(r"^Classifier: License ::", meta, re.M)  # SPDX expression only
    assert "BSD 3-Clause License" in license_text and "the l1coord developers" in license_text
    # optional extras are declared, and optional packages are not runtime requirements
    requires = re.findall(r"^Requires-Dist: (.*)$", meta, re.M)
    assert any(r.startswith("networkx") and 'extra == "graphs"' in r for r in requires)
    assert not any(r.startswith(("networkx", "control")) and "extra" not in r for r in requires)
    with tarfile.open(dist["sdist"]) as sd:
        members = {m.name.split("/", 1)[1] for m in sd.getmembers() if "/" in m.name}
    assert {
        "LICENSE",
        "CHANGELOG.md",
        "README.md",
        "pyproject.toml",
        "src/l1coord/__init__.py",
        "src/l1coord/py.typed",
    } <= members
    changelog = (ROOT / "CHANGELOG.md").read_text()
    assert f"## {version}" in changelog


@pytest.mark.slow  # about a minute: the wheel's copy of the kernels compiles afresh
def test_installed_wheel_runs_the_command(dist):
    tmp = dist["tmp"]
    site = tmp / "site"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "--no-deps",
            "--no-index",
            "--no-compile",
            "--quiet",
            "--target",
            str(site),
            str(dist["wheel"]),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    script = site / "bin" / "l1coord"
    assert script.is_file()
    elsewhere = tmp / "elsewhere"
    elsewhere.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    env["PYTHONPATH"] = str(site)  # the wheel's copy first; the source tree not at all

    probe = subprocess.run(
        [
            sys.executable,
            "-c",
            "import importlib.metadata as m, l1coord; "
            "print(l1coord.__file__); print(l1coord.__version__); print(m.version('l1coord'))",
        ],
        cwd=elsewhere,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert probe.returncode == 0, probe.stderr
    path, version, meta_version = probe.stdout.split()
    assert pathlib.Path(path).is_relative_to(site), path
    assert version == meta_version == _source_version()

    out = tmp / "run"
    run = subprocess.run(
        [sys.executable, str(script), "run", "ch2-mimo", "--set", "t_final=1", "--out", str(out)],
        cwd=elsewhere,
        env={**env, "PYTHONVERBOSE": "1"},
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert run.returncode == 0, run.stdout + run.stderr[-5000:]
    # every l1coord module the command imported came from the installed wheel
    loaded = set(re.findall(r"(/\S*/l1coord/\S*\.py)\b", run.stderr))
    assert any(p.endswith("/l1coord/cli.py") for p in loaded), sorted(loaded)[:5]
    outside = sorted(p for p in loaded if not pathlib.Path(p).is_relative_to(site))
    assert outside == [], outside[:5]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "success"
    assert (out / "result.nc").is_file()
