"""What a person sees in the web viewer: ``python -m analysis.screenshots``, a script, not a test.

It serves a short run (``train --serve``), opens the printed URL in Debian's Chromium driven by
Playwright, and saves screenshots during training (the learning curves growing) and after (the
recorded episodes): the mountain car's sweep, live and after, and the cliff walk's scene. Real
time waits, not virtual time; the GPU is SwiftShader's. Needs ``apt-get install -y chromium``
and ``pip install playwright`` (it drives /usr/bin/chromium and downloads no browser).

Writes ``live-mountaincar.png``, ``after-mountaincar.png`` and ``cliffwalk-scene.png`` into
``--out`` (default: scratch/screenshots/; docs/img/ holds the ones docs/recordings.md shows,
taken with ``--out docs/img``), and the runs into a temporary folder.
"""

from __future__ import annotations

import argparse
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox"]
SIZE = {"width": 1600, "height": 900}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def serve(task_args: list[str], out: Path, serve_for: float) -> tuple[subprocess.Popen, str]:
    """``train --serve`` on free ports: the process and the web viewer's URL it prints."""
    cmd = [sys.executable, "-m", "bqlmj.train", *task_args, "--serve", "--serve-for", str(serve_for)]
    cmd += ["--grpc-port", str(free_port()), "--web-port", str(free_port()), "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    for line in proc.stdout:
        if "watch at" in line:
            return proc, line.split("watch at ")[1].split()[0]
    raise SystemExit(f"analysis.screenshots: error: train ended without serving: {' '.join(cmd)}")


def rows(out: Path) -> int:
    path = out / "runs.csv"
    return max(0, len(path.read_text().splitlines()) - 1) if path.exists() else 0


def coloured(png: bytes, box: tuple[int, int, int, int]) -> int:
    """Pixels of a screenshot inside ``box`` (left, top, right, bottom) that are coloured (a
    plotted line, a drawn body), not the viewer's white, greys and black."""
    import io

    import numpy as np
    from PIL import Image

    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))[box[1] : box[3], box[0] : box[2]].astype(int)
    return int(((img.max(axis=2) - img.min(axis=2)) > 60).sum())


def shoot(
    browser, url: str, path: Path, box: tuple[int, int, int, int], wait: float, least: int = 2000, click=None
) -> None:
    """Open ``url``, and save a screenshot once ``box`` holds ``least`` coloured pixels (the data
    is drawn), or after ``wait`` seconds; says which, and when. ``click``: (x, y) of a tab to open
    first, once the page has drawn anything (the viewer is a canvas: no element to find)."""
    page = browser.new_page(viewport=SIZE)
    page.goto(url)
    t0 = time.monotonic()
    while click is not None:
        time.sleep(2.0)
        if coloured(page.screenshot(), (0, 60, SIZE["width"], 760)) > least or time.monotonic() - t0 > wait:
            page.mouse.click(*click)
            break
    while True:
        time.sleep(2.0)  # real time: the viewer's wasm loads, connects, takes in the data and draws
        png = page.screenshot()
        drawn = coloured(png, box) >= least
        if drawn or time.monotonic() - t0 > wait:
            break
    path.write_bytes(png)
    page.close()
    print(f"wrote {path}: {'drawn' if drawn else 'NOT drawn'} {time.monotonic() - t0:.0f} s after the page opened")


PLOT = (200, 60, 1290, 740)  # the live blueprint's time series (the panels beside it left out)
METHOD_TAB = (175, 50)  # the recording opens on its learning curves; its second tab is the method's ("sarsa")
SCENE = (0, 100, 800, 760)  # the recording's first tab: its scene (the cliff grid's red and green)
SERIES = (200, 60, 1600, 760)  # the recording's first tab: its learning curves, mean and band


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m analysis.screenshots", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path("scratch/screenshots"), help="where the PNGs go")
    ap.add_argument("--wait", type=float, default=90.0, help="the longest wait for the live curves to be drawn, s")
    ap.add_argument(
        "--after-wait",
        type=float,
        default=180.0,
        help="the longest wait for a whole recording to be drawn, s (17 MB: about 2 min in SwiftShader at load 4)",
    )
    args = ap.parse_args(argv)
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        print("analysis.screenshots: error: needs playwright: pip install playwright", file=sys.stderr)
        return 2
    if not Path(CHROMIUM).exists():
        print(f"analysis.screenshots: error: no {CHROMIUM}: apt-get install -y chromium", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp, sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        # The mountain car's defaults (12 methods x 100 runs) on MuJoCo and one worker: a sweep of a few
        # minutes (the equations' takes 30 s, less than the page needs to draw), the curves growing.
        mc = ["mountaincar", "--physics", "mujoco-native", "--workers", "1"]
        proc, url = serve(mc, Path(tmp) / "mc", serve_for=600)
        while rows(Path(tmp) / "mc") < 1:
            if proc.poll() is not None:
                raise SystemExit("analysis.screenshots: error: the mountain-car run ended early")
            time.sleep(0.5)
        shoot(browser, url, args.out / "live-mountaincar.png", PLOT, args.wait)
        print(f"  ({rows(Path(tmp) / 'mc')} of 1200 runs done when it was taken)")
        while not (Path(tmp) / "mc" / "episodes.rrd").exists():
            time.sleep(1)
        shoot(browser, url, args.out / "after-mountaincar.png", SERIES, args.after_wait, least=5000)
        proc.terminate()
        proc.wait()
        # The cliff walk: its scene (grid, cliff, goal, the agent's path).
        proc, url = serve(["cliffwalk", "--method", "sarsa", "--runs", "4"], Path(tmp) / "cw", serve_for=600)
        while not (Path(tmp) / "cw" / "episodes.rrd").exists():
            time.sleep(0.5)
        shoot(browser, url, args.out / "cliffwalk-scene.png", SCENE, args.after_wait, least=5000, click=METHOD_TAB)
        proc.terminate()
        proc.wait()
        browser.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
