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


@pytest.mark.slow  # starts a browser
def test_page_in_headless_chromium(server, tmp_path):
    sync_api = pytest.importorskip("playwright.sync_api", reason="the browser test needs the extra `browser`")
    if not (Path(CHROMIUM).exists() or shutil.which(CHROMIUM)):
        pytest.skip(f"no Chromium at {CHROMIUM} (Debian: apt-get install chromium)")
    shot = Path(os.environ.get("LCIL_SCREENSHOT", tmp_path / "page.png"))
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
        try:
            page = browser.new_page(viewport={"width": 700, "height": 1000})
            page.goto(server + "/")
            page.wait_for_selector("body[data-ready='1']", timeout=30_000)
            page.fill("#sentence", "please make a u-turn at krucza")
            page.press("#sentence", "Enter")
            page.wait_for_selector("#verdict[data-done='1']", timeout=120_000)
            text = page.inner_text("#verdict")
            page.screenshot(path=str(shot), full_page=True)
            drawn = page.evaluate("window.framesDrawn")
            # Pixels of the path's blue or the car's red: the canvas shows more than the map.
            marked = page.evaluate("""() => {
                const c = document.getElementById('map');
                const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
                let n = 0;
                for (let i = 0; i < d.length; i += 4) {
                    if ((d[i] === 31 && d[i+1] === 95 && d[i+2] === 191)
                        || (d[i] === 230 && d[i+1] === 57 && d[i+2] === 70)) n++;
                }
                return n;
            }""")
        finally:
            browser.close()
    assert "instruction: please make a u-turn at krucza" in text
    assert "words changed: dropped 'please'" in text
    assert "read as behaviour: multi/uturn_at_krucza" in text and "result: " in text
    assert drawn >= 2 and marked > 20
    assert shot.stat().st_size > 20_000
