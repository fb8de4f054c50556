"""``l1coord reproduce --quick``: every scenario, one self-contained page, checked in Chromium."""

import json
import os
import pathlib
import shutil

import pytest

from l1coord import reproduce as rp
from l1coord import scenarios
from l1coord.cli import main

ARTIFACTS = pathlib.Path(
    os.environ.get(
        "L1COORD_ARTIFACTS", pathlib.Path(__file__).resolve().parents[2] / "test-artifacts"
    )
)


@pytest.fixture(scope="module")
def report_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    code = main(["reproduce", "--quick", "--out", str(out)])
    return out, code


@pytest.mark.slow
def test_reproduce_quick_runs_everything_and_passes(report_dir):
    out, code = report_dir
    page = (out / "index.html").read_text()
    for sid in scenarios.ids():
        assert (out / sid / "metrics.json").is_file(), sid
        assert f"id='{sid}'" in page
        doc = json.loads((out / sid / "metrics.json").read_text())
        assert doc["status"] == "success", (sid, doc["message"])
    assert code == 0, "some expected property failed; see the report"
    assert "http://" not in page and "https://" not in page  # nothing to fetch
    assert "k_g = -A_m" in page and "-(df/du) B_m^-1 W" in page
    assert "numba" in page and "Run date" in page


def _browser():
    from playwright.sync_api import sync_playwright

    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    return sync_playwright, exe


@pytest.mark.slow
def test_report_page_in_headless_chromium(report_dir):
    try:
        sync_playwright, exe = _browser()
    except ImportError:
        exe, sync_playwright = None, None
    if exe is None or sync_playwright is None:
        if os.environ.get("CI"):
            pytest.fail(
                "CI must install Debian's chromium and the playwright package (.ci/run does)"
            )
        pytest.skip("chromium or playwright not installed (.ci/run installs them)")
    out, _ = report_dir
    page_text = (out / "index.html").read_text()
    expected_rows = page_text.count("<tr class='check ")
    errors = []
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
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto((out / "index.html").as_uri())
            page.wait_for_load_state("load")
            widths = page.evaluate(
                "Array.from(document.images).map(i => i.complete ? i.naturalWidth : 0)"
            )
            rows = page.evaluate("document.querySelectorAll('#summary tr.check').length")
            ARTIFACTS.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(ARTIFACTS / "report.png"), full_page=False)
        finally:
            browser.close()
    assert not errors, errors
    assert widths and all(w > 0 for w in widths), widths
    assert rows == expected_rows > 0
    assert rows >= len(scenarios.ids())  # at least one check per scenario
    assert (ARTIFACTS / "report.png").stat().st_size > 0


def test_a_failed_check_fails_the_command_and_shows_on_the_page(tmp_path, monkeypatch, capsys):
    real = rp._run_one

    def failing(sid, out_dir, quick, cache=None):
        rep = real(sid, out_dir, quick, cache)
        bad = rp.Check(sid, "an expected property that does not hold", "measured 1 > 0", False)
        return rp.ScenarioReport(**{**rep.__dict__, "checks": rep.checks + (bad,)})

    monkeypatch.setattr(rp, "_run_one", failing)
    code = main(["reproduce", "--quick", "--only", "ch2-mimo", "--out", str(tmp_path)])
    assert code == 1
    assert "1 of" in capsys.readouterr().err
    page = (tmp_path / "index.html").read_text()
    assert "an expected property that does not hold" in page
    assert "<tr class='check fail'>" in page and "&#10008;" in page
    # the reading of the printed text, stated plainly
    assert "No printed setting of section 2.4 reproduces it" in page
    assert "nonzero initial output" in page


def test_reproduce_json_and_progress_callback(tmp_path, capsys):
    code = main(
        ["reproduce", "--quick", "--only", "ch2-mimo", "--out", str(tmp_path / "a"), "--json"]
    )
    cap = capsys.readouterr()
    assert code == 0 and cap.err == ""
    doc = json.loads(cap.out)
    assert len(cap.out.strip().splitlines()) == 1
    assert doc["scenarios"] == ["ch2-mimo"] and doc["passed"] is True
    assert doc["n_checks"] >= 2 and doc["n_failed"] == 0 and doc["failed"] == []
    assert doc["report"] == str(tmp_path / "a" / "index.html")
    calls = []
    report = rp.reproduce(
        tmp_path / "b",
        quick=True,
        only="ch2-mimo",
        progress=lambda done, total: calls.append((done, total)),
    )
    assert calls == [(1, 1)] and report.passed
    assert capsys.readouterr().err == ""


def test_only_pattern_and_unknown_pattern(tmp_path, capsys):
    assert rp.select_ids("ch3-*") == [s for s in scenarios.ids() if s.startswith("ch3-")]
    assert rp.select_ids("mimo") == ["ch2-mimo"]
    assert main(["reproduce", "--only", "nothing-like-this", "--out", str(tmp_path)]) == 2
    assert "no scenario matches" in capsys.readouterr().err
