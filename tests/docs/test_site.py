"""The documentation site: built with warnings as errors, doctests run, checked in Chromium.

The build runs the quick variant of every registered scenario (into the run cache
that ``l1coord reproduce --quick`` shares, a directory of the test session, see
``tests/conftest.py`` and ``docs/_ext/l1coord_docs.py``).  The built
HTML is served on 127.0.0.1 and every page is loaded in headless Chromium:
no console errors, every image decodes, every internal link resolves.
"""

import functools
import http.server
import importlib
import os
import pathlib
import re
import shutil
import subprocess
import sys
import threading
import urllib.parse
import zlib
from html.parser import HTMLParser

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"

pytestmark = pytest.mark.slow


def _sphinx(builder: str, out: pathlib.Path, doctrees: pathlib.Path):
    cmd = [
        sys.executable,
        "-m",
        "sphinx",
        "-W",
        "--keep-going",
        "-n",
        "-q",
        "-b",
        builder,
        "-d",
        str(doctrees),
        str(DOCS),
        str(out),
    ]
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), env.get("PYTHONPATH", "")])
    return subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT, timeout=1800)


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    base = tmp_path_factory.mktemp("docs")
    proc = _sphinx("html", base / "html", base / "doctrees")
    assert proc.returncode == 0, proc.stdout[-5000:] + proc.stderr[-10000:]
    return base / "html"


def test_build_has_no_warnings(site):
    assert (site / "index.html").is_file()


def test_doctests_pass(site):
    out = site.parent / "doctest"
    proc = _sphinx("doctest", out, site.parent / "doctrees")
    assert proc.returncode == 0, proc.stdout[-5000:] + proc.stderr[-10000:]
    text = (out / "output.txt").read_text()
    summary = re.search(r"Doctest summary\n=+\n\s*(\d+) tests\n\s*(\d+) failures in tests", text)
    assert summary, text[-3000:]
    assert int(summary.group(2)) == 0 and int(summary.group(1)) >= 10, text[-3000:]
    # the tutorials' blocks and the docstrings' examples all ran
    for doc in (
        "tutorials/own_plant",
        "tutorials/own_law",
        "tutorials/cluster_sweep",
        "api/l1coord.l1.norm",
    ):
        assert f"Document: {doc}" in text, doc


def _public_modules():
    import pkgutil

    import l1coord

    names = ["l1coord"]
    for info in pkgutil.walk_packages(l1coord.__path__, "l1coord."):
        if not any(part.startswith("_") for part in info.name.split(".")):
            names.append(info.name)
    return names


def _objects_inventory(site):
    """Python object names in the built ``objects.inv`` (format version 2)."""
    raw = (site / "objects.inv").read_bytes()
    header = raw.split(b"\n", 4)
    assert header[0] == b"# Sphinx inventory version 2"
    names = set()
    for line in zlib.decompress(header[4]).decode().splitlines():
        match = re.match(r"(?x)(.+?)\s+(\S+):(\S+)\s+(-?\d+)\s+(\S+)\s+(.*)", line)
        if match and match.group(2) == "py":
            names.add(match.group(1))
    return names


def test_reference_lists_every_name_of_every_all(site):
    """Every ``modname.name`` of every public ``__all__`` is a target of the reference.

    A name that is documented under another module is still a target here (pointing
    there); the one exception is an attribute that shadows a submodule of the same
    name (``l1coord.l1.phi``), whose target is the submodule.  Every name also appears
    in its module's table, and every object is documented in full somewhere.
    """
    documented = _objects_inventory(site)
    missing = []
    for modname in _public_modules():
        mod = importlib.import_module(modname)
        assert hasattr(mod, "__all__"), f"{modname} has no __all__"
        assert modname in documented, f"module {modname} not in the reference"
        page = (site / "api" / f"{modname}.html").read_text()
        for name in mod.__all__:
            dotted = f"{modname}.{name}"
            if dotted not in documented or f">{name}<" not in page:
                missing.append(dotted)
    assert not missing, missing
    shadowed = importlib.import_module("l1coord.l1").phi
    assert "l1coord.l1.phi.phi" in documented and _resolve("l1coord.l1.phi.phi") is shadowed


def _resolve(dotted):
    """The object named by ``dotted`` (a module, then attributes), or None."""
    parts = dotted.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        try:
            for p in parts[i:]:
                obj = getattr(obj, p)
        except AttributeError:
            return None
        return obj
    return None


def _pages(site):
    """The built pages (``_static`` holds the theme's templates, not pages)."""
    return sorted(p for p in site.rglob("*.html") if "_static" not in p.relative_to(site).parts)


def test_one_page_per_scenario_with_its_figures(site):
    from l1coord import scenarios

    for sid in scenarios.ids():
        page = site / "scenarios" / f"{sid}.html"
        assert page.is_file(), sid
        text = page.read_text()
        assert "<img" in text, f"{sid}: no figure"
        assert "FAIL" not in text, f"{sid}: an expected property fails"


# ------------------------------------------------------------------------- the browser
class _Links(HTMLParser):
    def __init__(self):
        super().__init__()
        self.links = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "a" and a.get("href"):
            self.links.append(a["href"])
        if tag in ("img", "script") and a.get("src"):
            self.links.append(a["src"])
        if tag == "link" and a.get("href"):
            self.links.append(a["href"])


def _serve(directory):
    handler = functools.partial(_QuietHandler, directory=str(directory))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    return server, thread


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass


def _chromium():
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        sync_playwright = None
    if exe is None or sync_playwright is None:
        if os.environ.get("CI"):
            pytest.fail("CI must install Debian's chromium and the playwright package")
        pytest.skip("chromium or playwright not installed")
    return sync_playwright, exe


def test_internal_links_resolve(site):
    pages = _pages(site)
    broken = []
    for page in pages:
        parser = _Links()
        parser.feed(page.read_text())
        for link in parser.links:
            url = urllib.parse.urlsplit(link)
            if url.scheme or url.netloc:
                continue
            if not url.path:
                target = page
            else:
                target = (page.parent / urllib.parse.unquote(url.path)).resolve()
                if target.is_dir():
                    target = target / "index.html"
            if not target.is_file():
                broken.append(f"{page.relative_to(site)} -> {link}")
                continue
            if url.fragment and target.suffix == ".html":
                html = target.read_text()
                frag = urllib.parse.unquote(url.fragment)
                if f'id="{frag}"' not in html:
                    broken.append(f"{page.relative_to(site)} -> {link} (no anchor)")
    assert not broken, broken[:50]


def test_every_page_in_chromium(site):
    sync_playwright, exe = _chromium()
    pages = [p.relative_to(site).as_posix() for p in _pages(site)]
    assert len(pages) > 20
    server, thread = _serve(site)
    base = f"http://127.0.0.1:{server.server_address[1]}/"
    problems = []
    failed_requests = []
    n_images = 0
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(
                executable_path=exe,
                args=[
                    "--no-sandbox",
                    "--disable-gpu",
                    "--disable-quic",
                    "--no-first-run",
                    "--disable-background-networking",
                    "--disable-component-update",
                    "--disable-sync",
                ],
            )
            try:
                page = browser.new_page(viewport={"width": 1200, "height": 900})
                errors = []
                page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
                page.on("pageerror", lambda e: errors.append(str(e)))
                # a request still running when the next page is opened (the favicon) is
                # aborted by that navigation; every other failure counts
                page.on(
                    "requestfailed",
                    lambda r: (
                        failed_requests.append((r.url, r.failure))
                        if "ERR_ABORTED" not in (r.failure or "")
                        else None
                    ),
                )
                for rel in pages:
                    errors.clear()
                    response = page.goto(base + rel, wait_until="load")
                    if response is None or response.status != 200:
                        problems.append(f"{rel}: HTTP {response and response.status}")
                    page.evaluate(
                        "Promise.all(Array.from(document.images).map(i => "
                        "i.decode().catch(() => null)))"
                    )
                    widths = page.evaluate(
                        "Array.from(document.images).map(i => [i.currentSrc, "
                        "i.complete ? i.naturalWidth : 0])"
                    )
                    n_images += len(widths)
                    bad = [src for src, w in widths if not w > 0]
                    if bad:
                        problems.append(f"{rel}: images that do not decode: {bad}")
                    if errors:
                        problems.append(f"{rel}: console errors: {errors}")
            finally:
                browser.close()
    finally:
        server.shutdown()
        server.server_close()
        thread.join(timeout=10)
    assert not problems, problems
    assert not failed_requests, failed_requests
    from l1coord import scenarios

    assert n_images >= len(scenarios.ids())
