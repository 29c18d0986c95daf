"""HTML section of the report for closed-loop tendon-force control (examples/soleus_force_control.py).

:func:`control_report_section` turns the summary the example writes (``summary.json``: RMS
tracking errors per case, plant and controller; exactness and linearization checks; loop-tick
cost; figure file names) into a self-contained HTML fragment (figures embedded as base64 PNG),
without recomputing anything.
"""
from __future__ import annotations

import base64
import html
import json
from pathlib import Path

__all__ = ["control_report_section"]

_API = [
    ("closed_form_affine(p, l_mt, v_mt, F)", "exact dF~/dt = f + g u of the closed-form MTU; "
     "u = a f_L (c1 v~ + c0), maps u(a) and a(u)"),
    ("compliant_linearization(p, l_mt, v_mt, a, F)", "local linearization of the compliant MTU: "
     "d(dF~/dt)/da, d(dF~/dt)/dF~, local affine form f + g a"),
    ("activation_linearization(p, a, e), linearize_mtu(...)", "the first-order activation stage "
     "in front; the cascade's A and B matrices"),
    ("ClosedFormMTU(p)", "the closed-form MTU compiled for loops (floats for one muscle, arrays for many)"),
    ("feedback_linearization(model, kp, ki, dt, stage)", "u = (nu - f)/g, nu = dF_ref/dt + kp e + ki int e"),
    ("pi_feedforward(model, kp, ki, dt, stage)", "a = a_ff + kp e + ki int e, a_ff from the model at the target"),
    ("ActivationStage(p, dt)", "excitation from the activation command (inverse activation dynamics, observer)"),
    ("simulate_closed_loop(controller, MTUPlant(p, tendon), MTUTrajectory(...))",
     "1 kHz zero-order-hold loop, plant integrated by ROS2 substeps"),
]


def _load(results):
    base = None
    if isinstance(results, (str, Path)):
        path = Path(results)
        if path.is_dir():
            path = path / "summary.json"
        base = path.parent
        results = json.loads(path.read_text())
    else:
        d = results.get("out_dir")
        base = Path(d) if d else None
    return results, base


def _img(base, name, alt):
    if base is None or not name:
        return ""
    path = Path(base) / name
    if not path.exists():
        return f"<p><em>figure {html.escape(name)} not found</em></p>"
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return (f'<figure><img alt="{html.escape(alt)}" style="max-width:100%" '
            f'src="data:image/png;base64,{data}"><figcaption>{html.escape(alt)}</figcaption></figure>')


def _cell(value, threshold):
    ok = value < threshold
    color = "#e6f4e6" if ok else "#f8d7d7"
    return f'<td style="background:{color};text-align:right">{value:.3f}</td>'


def control_report_section(results) -> str:
    """HTML fragment for the report: ``results`` is the summary dict returned by
    ``examples/soleus_force_control.run()``, or the path of its ``summary.json`` (or folder)."""
    s, base = _load(results)
    e = html.escape
    thr = s["thresholds_percent_f0"]
    keys = [(k, p) for p in s["plants"] for k in s["controllers"]]
    out = ['<section id="force-control">',
           "<h2>Closed-loop control of musculotendon force (closed-form MTU)</h2>",
           f"<p>Muscle {e(s['muscle'])} of {e(s['model'])}, F0 = {s['f0']:.0f} N; loop period "
           f"{s['dt'] * 1e3:g} ms. Plants: " + "; ".join(f"<b>{e(p)}</b> = {e(d)}" for p, d in s["plants"].items())
           + ". Each controller runs on the closed-form model (its internal model) against each plant.</p>",
           "<h3>Control-affine form</h3>",
           "<p>dF~/dt is exactly affine, not in the activation a (v~ = (N - a f<sub>L</sub> c0)/(a f<sub>L</sub> c1 + β) "
           "is a Möbius function of a), but in the active fiber force of the linearized curve "
           "u = a f<sub>L</sub> (c1 v~ + c0): v~ = (N - u)/β, so dF~/dt = f(F~, l<sub>MT</sub>, v<sub>MT</sub>) + "
           "g(F~, l<sub>MT</sub>) u with g = k~<sub>T</sub> v<sub>max</sub>/(l<sub>s</sub> β cos α) &gt; 0. "
           "u(a) = a f<sub>L</sub> K/(a f<sub>L</sub> c1 + β), K = c1 N + β c0, is one to one, so the controllers "
           "work on u and map back to a.</p>",
           "<table><tr><th>function</th><th>what</th></tr>"
           + "".join(f"<tr><td><code>{e(a)}</code></td><td>{e(b)}</td></tr>" for a, b in _API) + "</table>"]
    ex, lin = s["exactness"], s["linearization"]
    out.append("<h3>Exactness and linearization</h3><ul>"
               f"<li>affine form f + g u(a) against <code>damped_tendon</code>'s dF~/dt: largest difference "
               f"{ex['affine_vs_damped_tendon']:.1e} (relative to max(1, |dF~/dt|), {ex['states']} random soleus states); "
               f"compiled scalar path: {ex['fused_scalar_vs_damped_tendon']:.1e}</li>"
               f"<li>compliant linearization against central differences (h = 1e-6, smooth states): "
               f"d/da {lin['d_activation']['max_relative_difference']:.1e} "
               f"(median {lin['d_activation']['median_relative_difference']:.1e}), "
               f"d/dF~ {lin['d_force']['max_relative_difference']:.1e} "
               f"(median {lin['d_force']['median_relative_difference']:.1e})</li></ul>")
    out.append("<h3>Tracking error (RMS, % of F0)</h3>"
               f"<p>Required: below {thr['damped']:g} % with the closed-form plant, below "
               f"{thr['compliant']:g} % with the compliant plant plus activation dynamics. Commanded "
               f"activation and excitation stayed in [{s['command_range'][0]:.3f}, {s['command_range'][1]:.3f}].</p>")
    head = "".join(f"<th>{e(k)}<br>{e(p)} plant</th>" for k, p in keys)
    rows = []
    for r in s["rms_error_percent_f0"]:
        rows.append(f"<tr><td>{e(r['case'])}</td>" + "".join(_cell(r[f'{k}|{p}'], thr[p]) for k, p in keys) + "</tr>")
    worst = "".join(f"<td style='text-align:right'>{max(r[f'{k}|{p}'] for r in s['rms_error_percent_f0']):.3f}</td>"
                    for k, p in keys)
    out.append(f"<table><tr><th>case</th>{head}</tr>{''.join(rows)}<tr><th>worst</th>{worst}</tr></table>")
    cost = s.get("step_cost_us")
    if cost:
        out.append("<h3>Cost of a loop tick (controller + closed-form plant step)</h3><table>"
                   "<tr><th>controller</th><th>one muscle (floats), µs</th>"
                   f"<th>{cost['n_leg_muscles']} leg muscles (arrays), µs</th><th>per muscle, µs</th></tr>"
                   + "".join(f"<tr><td>{e(k)}</td><td>{cost[k]['one_muscle_us']:.1f}</td>"
                             f"<td>{cost[k]['leg_43_us']:.0f}</td><td>{cost[k]['leg_43_us_per_muscle']:.1f}</td></tr>"
                             for k in s["controllers"])
                   + "</table><p>Target: at most 20 µs per muscle-step, i.e. a 1 kHz loop over the 43 muscles "
                   "of a leg in real time (medians on this machine; see benchmarks/RESULTS.md).</p>")
    figs = s.get("figures", {})
    for key, alt in (("dynamometer_damped", "dynamometer, closed-form plant: target (dashed) and achieved force; commands"),
                     ("dynamometer_compliant", "dynamometer, compliant plant with activation dynamics"),
                     ("walking", "walking: target (compliant static optimization) and achieved soleus force; commands")):
        out.append(_img(base, figs.get(key), alt))
    out.append("</section>")
    return "\n".join(out)
