"""`lcil serve`: the page in a real headless Chromium (skipped without one), and the JSON routes."""

from __future__ import annotations

import json
import os
import shutil
import threading
import urllib.error
import urllib.request
from pathlib import Path

import pytest

from lcil import Policy
from lcil.drive.server import DriveApp, make_server
from lcil.lang import sentences
from lcil.train import make_config, train

pytestmark = pytest.mark.usefixtures("one_torch_thread")

CHROMIUM = os.environ.get("LCIL_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
    "--disable-sync",
]


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    config = make_config("smoke", algo="elcil", experiment="multi-confusion", seeds=1)
    run = train(config, tmp_path_factory.mktemp("serve") / "elcil", progress=False)
    srv = make_server(DriveApp(Policy.load(run, unknown="drop"), run), port=0)
    thread = threading.Thread(target=srv.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{srv.server_address[1]}"
    srv.shutdown()
    srv.server_close()


def _post(url: str, body: bytes):
    req = urllib.request.Request(url + "/drive", data=body, headers={"Content-Type": "application/json"})
    try:
        with urllib.request.urlopen(req, timeout=120) as r:
            return r.status, json.loads(r.read())
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read())


def test_drive_route_returns_the_verdict_and_the_path(server):
    sentence = sentences("multi/uturn_at_krucza", "test", seed=0)[0]
    status, data = _post(server, json.dumps({"sentence": sentence}).encode())
    assert status == 200
    assert data["behavior"] == "multi/uturn_at_krucza" and data["intent"] == "grammar"
    assert len(data["points"]) == data["steps"] == len(data["headings"])
    assert data["result"] in ("success", "off_road", "stalled", "timeout", "wrong_branch")
    assert _post(server, b"not json")[0] == 400
    status, data = _post(server, json.dumps({"sentence": "please hurry"}).encode())
    assert status == 400 and "no word this learner knows" in data["error"]


def test_drive_route_refuses_choices_the_page_does_not_offer(server):
    with urllib.request.urlopen(server + "/info", timeout=120) as r:
        info = json.loads(r.read())
    assert [run["name"] for run in info["runs"]] == ["elcil"] and info["runs"][0]["seeds"] == [0]
    assert info["unknown"] == "drop" and "refuse" in info["unknown_policies"]
    for choice, said in (
        ({"run": "../elsewhere"}, "no run '../elsewhere' here; runs: elcil"),
        ({"seed": 7}, "seed 7 is not in run"),
        ({"seed": "0"}, '"seed" is a whole number'),
        ({"unknown": "guess"}, "no unknown-word policy 'guess'"),
    ):
        status, data = _post(server, json.dumps({"sentence": "turn left", **choice}).encode())
        assert status == 400 and said in data["error"], (choice, data)
    status, data = _post(server, json.dumps({"sentence": "please turn left", "unknown": "refuse"}).encode())
    assert status == 400 and "'please'" in data["error"]


_COUNT_COLOUR = """([r, g, b]) => {
    const c = document.getElementById('map');
    const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    let n = 0;
    for (let i = 0; i < d.length; i += 4) if (d[i] === r && d[i+1] === g && d[i+2] === b) n++;
    return n;
}"""
ROUTE, PATH, CAR, START = (244, 169, 0), (31, 95, 191), (230, 57, 70), (42, 157, 143)


def _shot(page, folder: Path, name: str) -> Path:
    path = folder / name
    page.screenshot(path=str(path), full_page=True)
    return path


@pytest.mark.slow  # starts a browser
def test_page_in_headless_chromium(server, tmp_path):
    sync_api = pytest.importorskip("playwright.sync_api", reason="the browser test needs the extra `browser`")
    if not (Path(CHROMIUM).exists() or shutil.which(CHROMIUM)):
        pytest.skip(f"no Chromium at {CHROMIUM} (Debian: apt-get install chromium)")
    shots = Path(os.environ.get("LCIL_SCREENSHOTS", tmp_path))
    shots.mkdir(parents=True, exist_ok=True)
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
        try:
            page = browser.new_page(viewport={"width": 1200, "height": 900})
            page.goto(server + "/")
            page.wait_for_selector("body[data-ready='1']", timeout=30_000)
            before = _shot(page, shots, "before.png")
            n_examples = page.locator("#examples .chip").count()
            n_paraphrases = page.locator("#examples .chip.paraphrase").count()
            policies = page.eval_on_selector_all("#unknown option", "os => os.map(o => o.value)")
            seeds = page.eval_on_selector_all("#seed option", "os => os.map(o => o.value)")
            canvas = page.evaluate("[document.getElementById('map').width, document.getElementById('map').height]")
            boxes = page.evaluate("window.labelBoxes")
            # Refusing unknown words, the page says which word inline, and drives nothing.
            page.select_option("#unknown", "refuse")
            page.fill("#sentence", "please make a u-turn at krucza")
            page.press("#sentence", "Enter")
            page.wait_for_selector("#error.shown", timeout=300_000)
            error = page.inner_text("#error")
            error_shot = _shot(page, shots, "error.png")
            # Dropping them, it drives: the planned route first, then the car.
            page.select_option("#unknown", "drop")
            page.click("#go")
            page.wait_for_function("['route', 'driving', 'done'].includes(window.phase)", timeout=300_000)
            route_px = page.evaluate(_COUNT_COLOUR, list(ROUTE))
            start_px = page.evaluate(_COUNT_COLOUR, list(START))
            page.wait_for_function("window.framesDrawn > 8 || window.phase === 'done'", timeout=300_000)
            during = _shot(page, shots, "during.png")
            page.wait_for_selector("#verdict[data-done='1']", timeout=300_000)
            after = _shot(page, shots, "after.png")
            summary = page.inner_text("#summary")
            dropped = page.eval_on_selector_all("#read-as mark.dropped", "ms => ms.map(m => m.textContent)")
            details_open = page.evaluate("document.querySelector('#verdict details').open")
            details = page.text_content("#details-text")
            error_hidden = page.evaluate("!document.getElementById('error').classList.contains('shown')")
            drawn = page.evaluate("window.framesDrawn")
            car_px = page.evaluate(_COUNT_COLOUR, list(CAR))
            # An example sentence drives when clicked.
            page.locator("#examples .chip").first.click()
            page.wait_for_function("window.phase === 'done' || window.phase === 'error'", timeout=300_000)
            example = _shot(page, shots, "example.png")
            clicked = page.input_value("#sentence")
            first_example = page.locator("#examples .chip").first.inner_text()
        finally:
            browser.close()
    assert n_examples >= 4 and 0 < n_paraphrases < n_examples
    assert policies[:4] == ["auto", "refuse", "drop", "spelling"] and seeds == ["0"]
    for b in boxes:  # every name on the map lies inside it, and a street's fits between its junctions
        assert b["x0"] >= 0 and b["x1"] <= canvas[0] and b["y0"] >= 0 and b["y1"] <= canvas[1], b
        assert b["room"] is None or b["width"] <= b["room"], b
    assert "roundabout" in [b["text"] for b in boxes]
    assert "'please'" in error
    assert route_px > 50 and start_px > 5  # the car stands on the start at first
    assert summary.endswith(".") and "\n" not in summary and "lanes driven" not in summary
    assert dropped == ["please"]
    assert not details_open and "instruction: please make a u-turn at krucza" in details and "result: " in details
    assert error_hidden and drawn >= 2 and car_px > 10
    assert clicked == first_example
    for shot in (before, error_shot, during, after, example):
        assert shot.stat().st_size > 20_000
