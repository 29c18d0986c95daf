"""The HTML report is one self-contained file whose every figure renders in a real browser
(headless Chromium); a screenshot of its first page is kept under results/ci/ as a CI artifact."""
from __future__ import annotations

import base64
import json
import os
import re
import shutil
import subprocess

import pytest

from conftest import ROOT
from test_pipeline_analyze import walk_results  # noqa: F401  (the shared session fixture)

CHROMIUM = next((p for p in ("/usr/bin/chromium", shutil.which("chromium"), shutil.which("chromium-browser"))
                 if p and os.path.exists(p)), None)
needs_chromium = pytest.mark.skipif(CHROMIUM is None, reason="Chromium not found at /usr/bin/chromium "
                                    "(.ci/run installs Debian's chromium package)")
ARTIFACT = ROOT / "results" / "ci" / "report_first_page.png"

# Appended to a copy of the report: after the load event (every image decoded or failed), count
# the images that have pixels and write the counts into the DOM, which --dump-dom prints.
RENDER_CHECK = """<script>
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var ok = imgs.filter(function (im) { return im.complete && im.naturalWidth > 0 && im.naturalHeight > 0; });
  var pre = document.createElement('pre');
  pre.id = 'render-check';
  pre.textContent = JSON.stringify({total: imgs.length, rendered: ok.length});
  document.body.appendChild(pre);
});
</script>"""


def _chromium(*args, timeout=120):
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", "--no-first-run",
           *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)


def rendered_figures(html_path, tmp_path) -> dict:
    page = tmp_path / ("check_" + html_path.name)
    page.write_text(html_path.read_text().replace("</body>", RENDER_CHECK + "</body>"))
    r = _chromium(f"--user-data-dir={tmp_path / 'profile'}", "--virtual-time-budget=20000", "--dump-dom",
                  page.as_uri())
    m = re.search(r'<pre id="render-check">([^<]*)</pre>', r.stdout)
    assert m, f"Chromium did not run the check (exit {r.returncode}): {r.stderr[-2000:]}"
    return json.loads(m.group(1))


@needs_chromium
def test_every_figure_renders_in_headless_chromium(walk_results, tmp_path):  # noqa: F811
    out, _ = walk_results
    report = out / "report.html"
    n_img = report.read_text().count("<img ")
    assert n_img >= 8
    assert rendered_figures(report, tmp_path) == {"total": n_img, "rendered": n_img}
    ARTIFACT.parent.mkdir(parents=True, exist_ok=True)
    ARTIFACT.unlink(missing_ok=True)
    r = _chromium(f"--user-data-dir={tmp_path / 'profile2'}", "--window-size=1280,1600",
                  f"--screenshot={ARTIFACT}", report.as_uri())
    assert ARTIFACT.is_file(), r.stderr[-2000:]
    png = ARTIFACT.read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    width, height = int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")
    assert (width, height) == (1280, 1600)


@needs_chromium
def test_the_render_check_sees_a_broken_figure(walk_results, tmp_path):  # noqa: F811
    out, _ = walk_results
    broken = tmp_path / "broken.html"
    broken.write_text((out / "report.html").read_text().replace("base64,iVBOR", "base64,AAAAiVBOR", 1))
    got = rendered_figures(broken, tmp_path)
    assert got["rendered"] == got["total"] - 1


def test_report_is_self_contained_and_carries_the_comparison(walk_results):  # noqa: F811
    out, s = walk_results
    html = (out / "report.html").read_text()
    assert not re.search(r"""(src|href)=["']?(https?:)?//""", html)
    assert "<script" not in html and "<link" not in html
    imgs = re.findall(r'<img [^>]*src="([^"]+)"', html)
    assert len(imgs) == html.count("<img ")
    for src in imgs:
        assert src.startswith("data:image/png;base64,")
        assert base64.b64decode(src.split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"
    g = s["comparison"]["rigid_vs_compliant"]["groups"]["triceps surae"]
    assert "Rigid against compliant tendon" in html
    assert f"{g['force_peak_N']['compliant']:.0f}" in html  # the summary's numbers are the report's
