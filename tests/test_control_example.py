"""examples/soleus_force_control.py runs (quick settings), writes its figures and summary, and the
report section renders them."""
from __future__ import annotations

import importlib.util
import json

from biomech.control import control_report_section

from conftest import ROOT


def test_example_and_report_section(tmp_path):
    spec = importlib.util.spec_from_file_location("soleus_force_control", ROOT / "examples" / "soleus_force_control.py")
    ex = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ex)
    s = ex.run(out=tmp_path, quick=True, timing=True)
    for name in s["figures"].values():
        assert (tmp_path / name).stat().st_size > 10_000
    saved = json.loads((tmp_path / "summary.json").read_text())
    assert saved["rms_error_percent_f0"] == s["rms_error_percent_f0"]
    rows = s["rms_error_percent_f0"]
    assert len(rows) == 4 + 1                                  # 2 levels x (step, ramp) + walking
    for row in rows:
        for key, value in row.items():
            if "|" in key:
                assert value < s["thresholds_percent_f0"][key.split("|")[1]]
    assert 0.0 <= s["command_range"][0] and s["command_range"][1] <= 1.0
    assert s["exactness"]["affine_vs_damped_tendon"] <= 1e-12
    assert s["linearization"]["d_activation"]["max_relative_difference"] < 1e-5
    cost = s["step_cost_us"]
    assert cost["n_leg_muscles"] == 43
    html = control_report_section(s)
    assert html.count("data:image/png;base64,") == 3
    assert "walking" in html and "feedback-linearization" in html
    assert control_report_section(tmp_path) == html           # from the saved folder
