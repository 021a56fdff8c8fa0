"""The replay page's size and frame rate (issue 24's targets), measured in headless Chromium.

    python bench/bench_html.py [--long-steps 3000]

A 14-UAV flight to its last arrival (`generate --uavs 14 --seed 1`, FEPF1): the page's
size (target <= 2 MB). A 1,000-UAV flight's first ``--long-steps`` control steps (a whole
one is about 14 minutes of flying here; the page's size grows with its length until the
default decimation, render.html.MAX_UAV_FRAMES, caps it): its size and the frame rate
while playing it at 16x in headless Chromium, measured by the page itself (target >= 30).
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fepf_pymunk import fly, generate, make_controller, summarize  # noqa: E402
from fepf_pymunk.render.html import write_html  # noqa: E402


def fps_in_chromium(page: Path, seconds: float = 4.0) -> float:
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    options = webdriver.ChromeOptions()
    options.binary_location = shutil.which("chromium")
    for flag in ("--headless=new", "--no-sandbox", "--window-size=1280,900", "--disable-dev-shm-usage"):
        options.add_argument(flag)
    driver = webdriver.Chrome(service=Service(shutil.which("chromedriver")), options=options)
    try:
        driver.get(page.as_uri())
        t0 = time.time()
        while not driver.execute_script("return window.replay && window.replay.ready") and time.time() - t0 < 120:
            time.sleep(0.2)
        driver.execute_script("window.replay.speed = 16; window.replay.togglePlay()")
        time.sleep(seconds)
        return float(driver.execute_script("return window.replay.fps"))
    finally:
        driver.quit()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--long-steps", type=int, default=3000)
    args = ap.parse_args()
    out = Path(tempfile.mkdtemp())
    w = generate(14, 1)
    f = fly(w, make_controller("fepf1", w))
    size = write_html(f, out / "14.html", summarize(f))
    print(f"14 UAVs, whole flight ({f.steps} steps): {size / 1e6:.2f} MB (target <= 2 MB: "
          f"{'met' if size <= 2e6 else 'MISSED'})")
    w = generate(1000, 1)
    f = fly(w, make_controller("fepf1", w), max_time=args.long_steps * w.dt)
    size = write_html(f, out / "1000.html", summarize(f))
    fps = fps_in_chromium(out / "1000.html")
    print(f"1,000 UAVs, first {f.steps} steps: {size / 1e6:.2f} MB; playing at 16x in headless Chromium: "
          f"{fps:.0f} frames/s (target >= 30: {'met' if fps >= 30 else 'MISSED'})")


if __name__ == "__main__":
    main()
