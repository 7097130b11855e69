"""fabkit studio in a real browser: Debian's chromium driven by playwright.

The server is the real ``fabkit studio`` process on a free 127.0.0.1 port. These
tests are not skipped: CI installs chromium (see .ci/run); without it they fail
with the reason.
"""

from __future__ import annotations

import io
import math
import os
from pathlib import Path

import numpy as np
import pytest
from studio_server import MIURA, Studio

CHROMIUM = os.environ.get("FABKIT_CHROMIUM", "/usr/bin/chromium")
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--use-gl=swiftshader",
        "--enable-unsafe-swiftshader"]


@pytest.fixture(scope="module")
def studio(tmp_path_factory):
    s = Studio(["--generate", MIURA], tmp_path_factory.mktemp("studio-out"))
    yield s
    s.stop()


@pytest.fixture(scope="module")
def browser():
    if not Path(CHROMIUM).exists():
        pytest.fail(f"{CHROMIUM} is missing: apt-get install -y chromium (see .ci/run)")
    from playwright.sync_api import sync_playwright
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield b
        b.close()


@pytest.fixture(scope="module")
def page(browser, studio):
    pg = browser.new_page(viewport={"width": 1500, "height": 850})
    errors: list[str] = []
    pg.errors = errors
    pg.on("console", lambda m: errors.append(f"console: {m.text}") if m.type == "error" else None)
    pg.on("pageerror", lambda e: errors.append(f"pageerror: {e}"))
    pg.goto(studio.url)
    pg.wait_for_function("window.studio && window.studio.ready === true", timeout=120_000)
    # what the page said once loaded: the module's tests share the page, in any order
    pg.load_errors = list(errors)
    pg.load_status = pg.locator("#status").inner_text()
    yield pg
    pg.close()


def _idle(page) -> None:
    page.wait_for_function("!window.studio.busy()", timeout=120_000)


def _pixels(page, selector: str) -> np.ndarray:
    from PIL import Image
    png = page.locator(selector).screenshot()
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int64)


def _edge_lengths(X, edges) -> np.ndarray:
    X = np.asarray(X)
    e = np.asarray(edges)
    return np.linalg.norm(X[e[:, 0]] - X[e[:, 1]], axis=1)


def test_page_loads_without_script_errors(page):
    assert page.load_errors == []
    assert "ready" in page.load_status


def test_views_are_drawn(page):
    # 3D view: the background is (244, 245, 247); the model covers a good part of it.
    # The module's tests share the page in any order (xdist), and a state another test
    # left (folded, dragged, reloaded) can cover less (4.6 % drawn, once, in a whole-
    # suite run), so the design state (7.7 % drawn) is shown first
    page.locator("#to-design").click()
    _idle(page)
    page.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
    img = _pixels(page, "#view3d canvas")
    drawn = np.any(np.abs(img - [244, 245, 247]) > 12, axis=-1).mean()
    assert drawn > 0.05, f"3D view is nearly empty ({drawn:.1%} drawn pixels)"
    # 2D views: mountain (red) and valley (blue) lines, as Origami Simulator colours them
    for sel in ("#developed", "#flatfolded"):
        img = _pixels(page, sel)
        red = ((img[..., 0] > 180) & (img[..., 1] < 90) & (img[..., 2] < 90)).sum()
        blue = ((img[..., 2] > 180) & (img[..., 0] < 90) & (img[..., 1] < 90)).sum()
        assert red > 50 and blue > 50, f"{sel}: {red} red and {blue} blue pixels"


def test_mouse_drag_moves_the_design_and_keeps_it_valid(page, studio):
    before = studio.get("/api/state")
    n = len(before["vertices"])
    k = 4 * 9 + 4  # an interior vertex of the 9×9-vertex Miura
    x, y = page.evaluate(f"window.studio.screenOf({k})")
    page.mouse.move(x, y)
    page.mouse.down()
    for i in range(1, 11):  # a slow hand: each move waits for its solver update
        page.mouse.move(x + 3 * i, y - 2 * i)
        _idle(page)
    page.mouse.up()
    _idle(page)
    page.wait_for_function(f"window.studio.state().version > {before['version']}",
                           timeout=60_000)
    after = studio.get("/api/state")
    X0, X1 = np.asarray(before["vertices"]), np.asarray(after["vertices"])
    assert X1.shape == (n, 3)
    moved = np.linalg.norm(X1 - X0, axis=1)
    size = np.linalg.norm(np.ptp(X0, axis=0))
    # a 36 px drag on a ~600 px view of the model: the grabbed vertex moves by
    # about a percent of the model size, far above any round-off
    assert moved[k] > 1e-3 * size, moved[k]
    assert moved[k] == pytest.approx(moved.max(), rel=0.5)
    assert after["residual"] < 1e-8
    assert page.errors == []


def test_fold_slider_changes_the_state_rigidly(page, studio):
    st = studio.get("/api/state")
    design = np.asarray(st["vertices"])
    page.locator("#fold").fill("150")
    _idle(page)
    page.wait_for_function("document.getElementById('t-label').textContent.includes('150')",
                           timeout=60_000)
    shown = np.asarray(page.evaluate("window.studio.positions()"))
    assert np.abs(shown - design).max() > 0.05 * np.linalg.norm(np.ptp(design, axis=0))
    # rigid folding keeps every crease length (Eq. 3 moves facets rigidly)
    np.testing.assert_allclose(_edge_lengths(shown, st["edges"]),
                               _edge_lengths(design, st["edges"]), rtol=1e-9, atol=1e-9)
    # and it is the state at t = 150° the server computes
    code, r = studio.post("/api/fold", {"t": math.radians(150)})
    assert code == 200
    np.testing.assert_allclose(shown, r["vertices"], atol=1e-9)
    page.locator("#to-design").click()
    assert page.errors == []


def test_saved_fold_reloads(page, studio, tmp_path):
    from fabkit import origami
    st = studio.get("/api/state")
    path = tmp_path / "design.fold"
    page.locator("#save-path").fill(str(path))
    page.locator("#save").click()
    page.wait_for_function("document.getElementById('status').textContent.includes('saved')",
                           timeout=60_000)
    # read back by the FOLD reader: same design state, still valid
    cm = origami.load(path)
    np.testing.assert_allclose(cm.vertices_coords, st["vertices"], atol=1e-9)
    assert cm.conditions().ok
    # and the page opens it again
    page.locator("#open-path").fill(str(path))
    page.locator("#open").click()
    page.wait_for_function("document.getElementById('status').textContent.includes('opened')",
                           timeout=60_000)
    again = studio.get("/api/state")
    np.testing.assert_allclose(again["vertices"], st["vertices"], atol=1e-9)
    assert again["residual"] < 1e-8
    assert again["source"] == str(path)
    assert page.errors == []


def test_unreadable_fold_is_a_message_not_a_dead_page(page, studio, tmp_path):
    bad = tmp_path / "broken.fold"
    bad.write_text("{ this is not json", encoding="utf-8")
    page.locator("#open-path").fill(str(bad))
    page.locator("#open").click()
    page.wait_for_function("document.getElementById('status').classList.contains('error')",
                           timeout=60_000)
    assert "broken.fold" in page.locator("#status").inner_text()
    # the page still works: the design is the one before
    assert studio.get("/api/state")["residual"] < 1e-8
    page.locator("#fold").fill("90")
    _idle(page)
    page.wait_for_function("document.getElementById('t-label').textContent.includes('90')",
                           timeout=60_000)
    assert "folded" in page.locator("#status").inner_text()
    # chromium logs the refused request itself; nothing else may go wrong
    others = [e for e in page.errors if "status of 400" not in e]
    assert others == []
    # the page is shared by this module's tests, in any order (xdist): the refused
    # request it logged is this test's, not theirs
    page.errors[:] = others
