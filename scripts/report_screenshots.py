"""Screenshots of the walk, run and jump trial reports (headless Chromium), for docs/.

``python scripts/report_screenshots.py [results folder]`` analyses the bundled walk (both feet's
cycles, 0.5-2.48 s), run (1.05-2.5 s) and drop jump, then writes docs/report_<task>.png (the
first 1280 x 4200 CSS pixels of each report). Needs Chromium (/usr/bin/chromium)."""
from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "examples"))


def screenshot(html: Path, png: Path, height: int = 4200) -> None:
    chromium = shutil.which("chromium") or "/usr/bin/chromium"
    subprocess.run([chromium, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", "--no-first-run",
                    f"--user-data-dir={html.parent / '.chromium'}", f"--window-size=1280,{height}",
                    f"--screenshot={png}", html.as_uri()], check=True, capture_output=True, timeout=180)


def main(out=ROOT / "results" / "screenshots") -> None:
    import jump_analysis
    import run_analysis
    import walk_analysis

    out = Path(out)
    runs = {"walk": lambda d: walk_analysis.run(d, t0=0.5, t1=2.48),
            "run": lambda d: run_analysis.run(d, t0=1.05, t1=2.5),
            "jump": lambda d: jump_analysis.run(d)}
    for task, run in runs.items():
        folder = out / task
        run(folder)
        screenshot(folder / "report.html", ROOT / "docs" / f"report_{task}.png")
        print(f"docs/report_{task}.png")


if __name__ == "__main__":
    main(*sys.argv[1:])
