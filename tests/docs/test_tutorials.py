"""Every tutorial runs as written: its commands, extracted from the page, at smoke scale.

A tutorial's runnable steps are its fenced blocks with a title, ```` ```bash title="..." ````
or ```` ```python title="..." ````; untitled blocks are illustrations (a server, a cluster's
address, a venv of its own). A page whose commands are too big for a test says how to shrink
them in a comment, `<!-- smoke: OLD => NEW ; OLD2 => NEW2 -->`, and the test runs them so.
Each tutorial runs in a fresh folder of its own, with `lcil`, `python` and `pip install` the
checkout's (a package installed by a tutorial goes into that folder, not the environment).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
TUTORIALS = sorted((ROOT / "docs" / "tutorials").glob("*.md"))
BLOCK = re.compile(r'^```(?P<lang>bash|python) title="[^"]*"\n(?P<body>.*?)^```$', re.S | re.M)
SMOKE = re.compile(r"<!-- smoke: (?P<rules>.*?) -->")

# The checkout's tools, whatever the PATH holds: a tutorial says `lcil` and `python`.
PRELUDE = """set -euo pipefail
python() { "$LCIL_PYTHON" "$@"; }
lcil() { "$LCIL_PYTHON" -m lcil "$@"; }
pip() {
  if [ "$1" = install ]; then shift
    "$LCIL_PYTHON" -m pip install -q --no-deps --no-build-isolation --target "$TUTORIAL_SITE" "$@"
  else "$LCIL_PYTHON" -m pip "$@"; fi
}
"""


def steps(page: Path) -> list[tuple[str, str]]:
    """(language, code) of each titled block, with the page's smoke rules applied."""
    text = page.read_text(encoding="utf-8")
    rules = [r.split("=>") for m in SMOKE.finditer(text) for r in m["rules"].split(";")]
    out = []
    for m in BLOCK.finditer(text):
        body = m["body"]
        for old, new in rules:
            body = body.replace(old.strip(), new.strip())
        out.append((m["lang"], body))
    return out


def script(page: Path) -> str:
    lines = [PRELUDE]
    for lang, body in steps(page):
        if lang == "bash":
            lines.append(body)
        else:
            lines.append(f"python - <<'TUTORIAL_PY'\n{body}TUTORIAL_PY\n")
    return "\n".join(lines)


def test_every_tutorial_has_steps() -> None:
    assert TUTORIALS
    empty = [p.name for p in TUTORIALS if not steps(p)]
    assert not empty, f"tutorials without a titled command block: {empty}"


def test_smoke_rules_change_the_commands() -> None:
    gpu = ROOT / "docs" / "tutorials" / "thesis-on-a-gpu.md"
    (_lang, body), *_ = steps(gpu)
    assert "--preset smoke" in body and "--preset thesis" not in body and "--device cuda" not in body


@pytest.mark.slow  # trains, drives, exports: minutes each on a busy machine
@pytest.mark.timeout(1800)
@pytest.mark.parametrize("page", TUTORIALS, ids=[p.stem for p in TUTORIALS])
def test_tutorial_runs_as_written(page: Path, tmp_path: Path) -> None:
    site = tmp_path / "site-packages"
    env = {
        **os.environ,
        "LCIL_PYTHON": sys.executable,
        "TUTORIAL_SITE": str(site),
        "PYTHONPATH": os.pathsep.join([str(site), str(ROOT / "src"), os.environ.get("PYTHONPATH", "")]),
        "MINARI_DATASETS_PATH": str(tmp_path / "minari"),
        "SB3_LOGDIR": str(tmp_path / "sb3"),  # else SB3's logger leaves an SB3-<date> folder in the temp dir
        "OMP_NUM_THREADS": "1",
        "SDL_VIDEODRIVER": "dummy",
        "MPLBACKEND": "Agg",
    }
    (tmp_path / "examples").symlink_to(ROOT / "examples")
    done = subprocess.run(
        ["bash", "-c", script(page)], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=1700
    )
    assert done.returncode == 0, f"{page.name}:\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
