"""`lcil serve`: a local web page to type an instruction and watch the car drive it.

A standard-library HTTP server (`http.server`, one thread per request, the policy behind
a lock) with four routes:

| route | what |
|---|---|
| `GET /` | the page (`page.html`): a text box, a canvas with the map, the verdict underneath |
| `GET /map.png` | the whole map (`lcil.viz.raster`), the canvas's background |
| `GET /info` | JSON: the run, its algorithm, the unknown-word policy, the map picture's size |
| `POST /drive` | JSON `{"sentence": ...}` → the verdict (`lcil.drive.episode.Drive.verdict`) and the \
trajectory in map-picture pixels; `{"error": ...}` with status 400 for a sentence it cannot drive |

The page replays the trajectory in the canvas (all of it in about five seconds, whatever
its length), then writes the verdict under it. It listens on 127.0.0.1 unless told
otherwise: it is meant for one person at their own machine.
"""

from __future__ import annotations

import io
import json
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from pathlib import Path
from typing import Any

from PIL import Image

from lcil.drive.episode import drive
from lcil.drive.intent import StartError
from lcil.lang.encoder import EncoderUnavailableError
from lcil.lang.unknown import NoKnownWordError
from lcil.lang.word2vec import OutOfVocabularyError
from lcil.policy import Policy
from lcil.viz.raster import map_raster

MAP_WIDTH = 640
"""Width of the map picture on the page, px."""

_MAX_BODY = 10_000  # bytes: an instruction is a sentence, not a file


class DriveApp:
    """What the server serves: one policy, the map picture, the page."""

    def __init__(self, policy: Policy, run: str | Path = "", seed: int = 0) -> None:
        self.policy = policy
        self.run = str(run)
        self.seed = int(seed)
        self.raster = map_raster(width=MAP_WIDTH)
        buf = io.BytesIO()
        Image.fromarray(self.raster.image).save(buf, format="PNG")
        self.map_png = buf.getvalue()
        self.page = (resources.files("lcil.drive") / "page.html").read_bytes()
        self.lock = threading.Lock()

    def info(self) -> dict:
        w, h = self.raster.size
        return {
            "run": self.run,
            "algo": getattr(self.policy, "algo", ""),
            "seed": self.seed,
            "unknown": getattr(self.policy, "unknown", "refuse"),
            "width": w,
            "height": h,
        }

    def drive(self, sentence: str) -> dict:
        """The verdict and the trajectory of `sentence`; ValueError with a message to show."""
        with self.lock:
            d = drive(self.policy, sentence, seed=self.seed)
        px = self.raster.to_pixels(d.trajectory[:, :2])
        return {
            **d.verdict(),
            "text": d.describe(),
            "points": [[round(float(u), 1), round(float(v), 1)] for u, v in px],
            "headings": [round(float(t), 3) for t in d.trajectory[:, 2]],
        }


def _handler(app: DriveApp) -> type[BaseHTTPRequestHandler]:
    class Handler(BaseHTTPRequestHandler):
        def log_message(self, format: str, *args: Any) -> None:
            pass  # a quiet server: the terminal shows the URL only

        def _send(self, status: int, body: bytes, kind: str) -> None:
            self.send_response(status)
            self.send_header("Content-Type", kind)
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Cache-Control", "no-store")
            self.end_headers()
            self.wfile.write(body)

        def _json(self, status: int, data: dict) -> None:
            self._send(status, json.dumps(data).encode(), "application/json")

        def do_GET(self) -> None:
            if self.path in ("/", "/index.html"):
                self._send(HTTPStatus.OK, app.page, "text/html; charset=utf-8")
            elif self.path == "/map.png":
                self._send(HTTPStatus.OK, app.map_png, "image/png")
            elif self.path == "/info":
                self._json(HTTPStatus.OK, app.info())
            else:
                self._json(HTTPStatus.NOT_FOUND, {"error": f"no page {self.path}"})

        def do_POST(self) -> None:
            if self.path != "/drive":
                self._json(HTTPStatus.NOT_FOUND, {"error": f"no page {self.path}"})
                return
            try:
                n = int(self.headers.get("Content-Length", "0"))
                if not 0 < n <= _MAX_BODY:
                    raise ValueError(f"send a JSON body of at most {_MAX_BODY} bytes")
                body = json.loads(self.rfile.read(n))
                sentence = body.get("sentence") if isinstance(body, dict) else None
                if not isinstance(sentence, str):
                    raise ValueError('send {"sentence": "..."}')
                self._json(HTTPStatus.OK, app.drive(sentence))
            except OutOfVocabularyError as e:
                hint = f" (did you mean {e.suggestion!r}?)" if e.suggestion else ""
                self._json(
                    HTTPStatus.BAD_REQUEST,
                    {
                        "error": f"the learner does not know the word {e.word!r}{hint}; "
                        "restart with --unknown drop, spelling, vector or encoder"
                    },
                )
            except (NoKnownWordError, StartError, EncoderUnavailableError, ValueError) as e:
                self._json(HTTPStatus.BAD_REQUEST, {"error": str(e)})

    return Handler


def make_server(app: DriveApp, host: str = "127.0.0.1", port: int = 8765) -> ThreadingHTTPServer:
    """The server (not started: call `serve_forever`); port 0 picks a free one."""
    server = ThreadingHTTPServer((host, port), _handler(app))
    server.daemon_threads = True
    return server
