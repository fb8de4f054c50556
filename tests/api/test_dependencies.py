"""Every third-party import of the library and of the tests is declared in pyproject.toml.

Imports are read with :mod:`ast` (all of them: top level, inside functions and ``try``
blocks), import names are mapped to distributions with
:func:`importlib.metadata.packages_distributions`, the standard library is
:data:`sys.stdlib_module_names`, and modules of the tree itself are local.

* an import under ``src/`` must be a runtime dependency or in some extra (optional
  imports such as networkx sit in extras);
* an import under ``tests/`` must be a runtime dependency or in the ``test`` extra,
  because ``pip install ".[test]" && python -m pytest`` is how the suite runs.
"""

from __future__ import annotations

import ast
import importlib.metadata
import pathlib
import re
import sys
import tomllib

ROOT = pathlib.Path(__file__).resolve().parents[2]

_NAME = re.compile(r"\s*([A-Za-z0-9][A-Za-z0-9._-]*)\s*(?:\[([^\]]*)\])?")


def normalize(name: str) -> str:
    """PEP 503 normalised distribution name."""
    return re.sub(r"[-_.]+", "-", name).lower()


#: Calls that import the module named by their first (string) argument: the library's
#: lazy import of optional packages, and importlib's.
_IMPORT_CALLS = {"require", "import_module", "__import__"}


def top_level_imports(path: pathlib.Path) -> set[str]:
    """Top-level names of the absolute imports of one file, including imports by name
    (``require("networkx", ...)``, ``importlib.import_module("x")``)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
        elif isinstance(node, ast.Call) and node.args:
            func = node.func
            called = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", None)
            arg = node.args[0]
            if (
                called in _IMPORT_CALLS
                and isinstance(arg, ast.Constant)
                and isinstance(arg.value, str)
                and not arg.value.startswith(".")
            ):
                names.add(arg.value.split(".")[0])
    return names


def local_modules(*roots: pathlib.Path) -> set[str]:
    """Names importable from the tree itself: every module file and package directory."""
    names = set()
    for root in roots:
        for path in root.rglob("*.py"):
            names.add(path.stem)
            names.update(part for part in path.relative_to(root).parts[:-1])
    return names


def _requirement(text: str) -> tuple[str, list[str]]:
    match = _NAME.match(text)
    if match is None:
        raise ValueError(f"cannot read requirement {text!r}")
    extras = [e.strip() for e in (match.group(2) or "").split(",") if e.strip()]
    return normalize(match.group(1)), extras


def _extra_requirements(dist: str, extra: str) -> set[str]:
    """Distributions that ``dist[extra]`` adds, from the installed metadata."""
    try:
        requires = importlib.metadata.requires(dist) or []
    except importlib.metadata.PackageNotFoundError:
        return set()
    marker = re.compile(r"extra\s*==\s*['\"]" + re.escape(extra) + r"['\"]")
    return {_requirement(r)[0] for r in requires if marker.search(r)}


def declared(pyproject: dict, extras: list[str] | None) -> set[str]:
    """Normalised distributions declared as runtime dependencies plus the given extras
    (``None``: every extra), with the distributions of requested extras (``dask[x]``)."""
    project = pyproject.get("project", {})
    reqs = list(project.get("dependencies", []))
    optional = project.get("optional-dependencies", {})
    for name, items in optional.items():
        if extras is None or name in extras:
            reqs.extend(items)
    out = set()
    for req in reqs:
        dist, req_extras = _requirement(req)
        out.add(dist)
        for extra in req_extras:
            out |= _extra_requirements(dist, extra)
    return out


def distributions_of(module: str, mapping: dict[str, list[str]]) -> set[str]:
    """Distributions that provide an import name (the name itself when none is installed)."""
    return {normalize(d) for d in mapping.get(module, [module])}


def undeclared(root: pathlib.Path) -> dict[str, list[str]]:
    """``{"src": [...], "tests": [...]}``: third-party imports not declared for that tree,
    each as ``"module (distribution) in path"``."""
    pyproject = tomllib.loads((root / "pyproject.toml").read_text(encoding="utf-8"))
    mapping = importlib.metadata.packages_distributions()
    trees = {"src": (root / "src", None), "tests": (root / "tests", ["test"])}
    local = local_modules(*(path for path, _ in trees.values() if path.is_dir()))
    project = normalize(pyproject.get("project", {}).get("name", ""))
    report: dict[str, list[str]] = {}
    for label, (tree, extras) in trees.items():
        allowed = declared(pyproject, extras) | {project}
        missing = []
        for path in sorted(tree.rglob("*.py")) if tree.is_dir() else []:
            for module in sorted(top_level_imports(path)):
                if module in sys.stdlib_module_names or module in local:
                    continue
                dists = distributions_of(module, mapping)
                if not dists & allowed:
                    missing.append(
                        f"{module} ({', '.join(sorted(dists))}) in {path.relative_to(root)}"
                    )
        report[label] = missing
    return report


# -- the project ----------------------------------------------------------------------
def test_every_third_party_import_is_declared():
    report = undeclared(ROOT)
    assert report == {"src": [], "tests": []}, report


def test_the_scan_sees_the_known_optional_imports():
    # networkx and control are imported lazily inside functions; the scan must see them.
    src_imports = set()
    for path in (ROOT / "src").rglob("*.py"):
        src_imports |= top_level_imports(path)
    assert {"networkx", "control", "numpy", "numba"} <= src_imports
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    assert "networkx" in declared(pyproject, ["graphs"])
    assert {"networkx", "control", "build", "twine"} <= declared(pyproject, ["test"])
    assert "networkx" not in declared(pyproject, [])  # optional at run time


def test_lazy_imports_name_an_existing_extra():
    from l1coord._optional import _EXTRAS

    optional = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"][
        "optional-dependencies"
    ]
    for module, (dist, extra) in _EXTRAS.items():
        assert extra in optional, module
        assert normalize(dist) in {_requirement(r)[0] for r in optional[extra]}, module


# -- the check itself, on a temporary tree ------------------------------------------------
def _tree(
    tmp_path: pathlib.Path,
    src: str,
    test: str,
    deps: list[str],
    test_extra: list[str],
    other_extra: list[str] | None = None,
) -> pathlib.Path:
    (tmp_path / "src" / "pkg").mkdir(parents=True)
    (tmp_path / "src" / "pkg" / "__init__.py").write_text("")
    (tmp_path / "src" / "pkg" / "core.py").write_text(src)
    (tmp_path / "tests").mkdir()
    (tmp_path / "tests" / "helpers.py").write_text("import json\n")
    (tmp_path / "tests" / "test_core.py").write_text(test)
    extras = {"test": test_extra, **({"extra": other_extra} if other_extra else {})}
    lines = [
        "[project]",
        'name = "pkg"',
        f"dependencies = {deps!r}".replace("'", '"'),
        "[project.optional-dependencies]",
    ]
    lines += [f"{k} = {v!r}".replace("'", '"') for k, v in extras.items()]
    (tmp_path / "pyproject.toml").write_text("\n".join(lines) + "\n")
    return tmp_path


SRC = (
    "import os\nimport numpy as np\nfrom . import core\nfrom ._optional import require\n\n"
    "def f():\n    import PIL.Image\n\ndef g():\n    return require('.relative', 'g')\n"
)
TEST = "import helpers\nimport pkg.core\nimport pytest\nfrom numpy import testing\n"


def test_check_fails_on_an_undeclared_import(tmp_path):
    # PIL is imported inside a function; its distribution (pillow) has another name.
    root = _tree(tmp_path, SRC, TEST, ["numpy>=1.26"], ["pytest>=8"])
    report = undeclared(root)
    assert len(report["src"]) == 1 and report["src"][0].startswith("PIL (pillow) in src")
    assert report["tests"] == []


def test_check_passes_once_declared_with_any_spelling(tmp_path):
    root = _tree(tmp_path, SRC, TEST, ["NumPy>=1.26", "Pillow>=10"], ["pytest>=8"])
    assert undeclared(root) == {"src": [], "tests": []}


def test_optional_extra_counts_for_src_but_not_for_tests(tmp_path):
    root = _tree(
        tmp_path,
        SRC,
        TEST + "import PIL\n",
        ["numpy>=1.26"],
        ["pytest>=8"],
        other_extra=["pillow>=10"],
    )
    report = undeclared(root)
    assert report["src"] == []
    assert [r.split(" in ")[0] for r in report["tests"]] == ["PIL (pillow)"]


def test_uninstalled_module_is_reported_under_its_own_name(tmp_path):
    lazy = "def h():\n    return require('surely_not_installed_xyz', 'h')\n"
    root = _tree(tmp_path, SRC + lazy, TEST, ["numpy", "pillow"], ["pytest"])
    assert [r.split(" in ")[0] for r in undeclared(root)["src"]] == [
        "surely_not_installed_xyz (surely-not-installed-xyz)"
    ]


def test_extras_of_a_declared_requirement_count(tmp_path):
    # dask[distributed] declares distributed through dask's own metadata
    root = _tree(
        tmp_path,
        "import distributed\n",
        "import pytest\n",
        ["dask[distributed]>=2024.1"],
        ["pytest"],
    )
    assert undeclared(root)["src"] == []
    root2 = _tree(
        tmp_path / "b", "import distributed\n", "import pytest\n", ["dask>=2024.1"], ["pytest"]
    )
    assert len(undeclared(root2)["src"]) == 1
