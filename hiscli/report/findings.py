"""Key results of a results tree: what each output folder found, in plain words with units.

`folder_view` turns one output folder (its typed result, see `hiscli/results.py` and `summaries.py`) into a
verdict line, the key numbers and small tables; `headline` collects the findings of the whole tree for the
top of the page.
Numbers are formatted here, once: k_v in 10⁹ kg s⁻¹ m⁻⁴, ε (Eq. 8) always at one scale, 10⁻⁶.
"""

from __future__ import annotations

import re
import shlex
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hiscli.diagnosis.results import (
    OUTCOME_WORDS,
    CandidateSummary,
    DiagnosisResult,
    effect_text,
    outcome_sentence,
)
from hiscli.fitting.results import FitForcedResult, FitFreeResult, FitReportSummary, VehicleFitFreeResult
from hiscli.model.results import ModeSummary, PredictResult, RideResult
from hiscli.report.gather import OutputFolder
from hiscli.results import Provenance, Result

DASH = "–"
EPS_SCALE, EPS_LABEL = 1e-6, "× 10⁻⁶"  # ε is shown at this one scale everywhere
KV_UNIT = "kg s⁻¹ m⁻⁴"

# units of parameters, by the last part of their name (SI; as the results hold them)
UNITS = {"stiffness": "N/m", "damping": "N s/m", "loss_factor": "", "knee_flow": "m³/s", "slope_ratio": "",
         "force": "N", "n": "", "thermal_time_constant": "s", "bulk_modulus": "Pa", "gain": "", "delay": "s",
         "offset": "m", "bore": "m", "gas_volume": "m³", "volume": "m³", "loss_coefficient": KV_UNIT,
         "k_v": KV_UNIT, "k_v_cyl": KV_UNIT, "k_v_acc": KV_UNIT, "area": "m²", "mass": "kg",
         "precharge": "Pa", "pressure": "Pa", "polytropic_index": ""}
FIT_UNITS = {("top_mount_compliance", "compliance"): "m/N", ("fluid_compliance", "compliance"): "Pa⁻¹"}
PER_STRUT = {"stiffness", "damping", "force"}
LEGEND = ("ε: Eq. 8 error of the transmissibility magnitudes ({eps}); ΔAICc: change of the corrected Akaike "
          "criterion when the effect is added (below −10 is strong support); LM score: the screening "
          "(Lagrange-multiplier) test of the baseline's gradient; LR: likelihood-ratio statistic of the "
          "refit, "
          "p its p-value.")


def num(x: Any) -> float | None:
    """A finite number, or None."""
    if isinstance(x, bool) or not isinstance(x, int | float):
        return None
    x = float(x)
    return x if x == x and abs(x) != float("inf") else None


def sci(x: Any, digits: int = 3) -> str:
    """6.1 × 10⁶ rather than 6.1e+06; plain for 0.001 ≤ |x| < 10⁴."""
    v = num(x)
    if v is None:
        return DASH
    text = f"{v:.{digits}g}"
    m = re.fullmatch(r"(-?[\d.]+)e([+-])0*(\d+)", text)
    if not m:
        return text.replace("-", "−")
    sup = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")
    return f"{m[1].replace('-', '−')} × 10{(('-' if m[2] == '-' else '') + m[3]).translate(sup)}"


def qty(x: Any, unit: str, digits: int = 3) -> str:
    text = sci(x, digits)
    return text if text == DASH or not unit else f"{text} {unit}"


def kv(x: Any, digits: int = 4) -> str:
    """A loss coefficient in 10⁹ kg s⁻¹ m⁻⁴, the paper's scale (a tiny one, e.g. at its bound 0, as it is)."""
    v = num(x)
    if v is None:
        return DASH
    return f"{kv9(v, digits)} × 10⁹ {KV_UNIT}" if v == 0 or abs(v) >= 1e6 else qty(v, KV_UNIT)


def kv9(x: Any, digits: int = 4) -> str:
    v = num(x)
    return DASH if v is None else sci(v / 1e9, digits)


def apart(lo: Any, hi: Any) -> int:
    """The fewest significant digits (4 to 8) that tell an interval's two ends apart."""
    return next((d for d in range(4, 9) if kv9(lo, d) != kv9(hi, d)), 8)


def eps(x: Any, digits: int = 3, unit: bool = True) -> str:
    """ε at the page's one scale."""
    v = num(x)
    if v is None:
        return DASH
    v /= EPS_SCALE
    text = f"{v:.0f}" if abs(v) >= 10 ** digits else f"{v:.{digits}g}"
    return text + (f" {EPS_LABEL}" if unit else "")


def bar(x: Any) -> str:
    v = num(x)
    return DASH if v is None else f"{v / 1e5:g} bar"


def unit_of(name: str, effect: str | None = None) -> str:
    key = name.rsplit(".", 1)[-1]
    return FIT_UNITS.get((effect, key), UNITS.get(key, ""))


def _pm(se: float | None) -> str:
    return f" ± {sci(se, 2)}" if se is not None else ""


def params_text(params: dict[str, Any], effect: str | None = None) -> str:
    out = []
    for k, v in params.items():
        per = " per strut" if k in PER_STRUT else ""
        value = v if isinstance(v, str) else qty(v, unit_of(k, effect))  # e.g. an instrument's channel
        out.append(f"{k.replace('_', ' ')} {value}{per}")
    return ", ".join(out) or DASH


@dataclass
class Table:
    """A small table of strings, with its caption and a one-line legend."""

    caption: str
    columns: list[str]
    rows: list[list[str]]
    legend: str = ""

    def numeric(self) -> list[bool]:
        """Columns to right-align: those whose cells all read as numbers."""
        num = re.compile(r"[-+−]?[\d.]+( × 10[⁻⁰¹²³⁴⁵⁶⁷⁸⁹]+)?|–")
        return [all(num.fullmatch(r[i]) for r in self.rows) for i in range(len(self.columns))]


@dataclass
class View:
    """What the page says about one output folder, before its files (tables, figures) follow."""

    verdict: str = ""
    tone: str = "info"  # ok, warn, bad, info: the verdict box's colour
    key: list[tuple[str, str]] = field(default_factory=list)
    tables: list[Table] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    findings: list[tuple[str, str]] = field(default_factory=list)  # (group, sentence) for the headline
    lead_figures: tuple[str, ...] = ()  # name prefixes of the figures shown first, in order
    hide_tables: tuple[str, ...] = ()  # *.md tables the view shows better itself
    import_warnings: list[str] = field(default_factory=list)  # "<input>: <warning>", shown by the verdict
    synthetic: str = ""  # a line saying the inputs are synthetic (virtual rig), "" for measured or none

    def warn_imports(self, by_file: dict[str, list[str]]) -> None:
        """Show the inputs' import warnings beside the verdict, make it a warning and say so in the finding
        (specs/daq-import.md, "Warnings travel")."""
        self.import_warnings = [f"{file}: {w}" for file, ws in by_file.items() for w in ws]
        if not self.import_warnings:
            return
        if self.tone in ("ok", "info"):
            self.tone = "warn"
        said = (f" The import of {len([f for f in by_file if by_file[f]])} input(s) warned "
                f"({len(self.import_warnings)} warning(s), shown with the result).")
        self.findings = [(g, t + said) for g, t in self.findings]


# ---------------------------------------------------------------------------------------------------------
# one function per command


def _modes_text(modes: list[ModeSummary], names=("bounce", "roll")) -> str:
    by = {m.name: m for m in modes}
    return "; ".join(f"{n} {sci(by[n].frequency_Hz)} Hz (ζ {sci(by[n].zeta, 2)})" for n in names if n in by)


def view_vehicle(s: PredictResult, name: str) -> View:
    """`his predict` on vehicle topology configs: body modes and the roll/pitch/warp stiffness ratios."""
    body = ("bounce", "roll", "pitch", "warp")
    lines = [f"{c.label or c.name}: {_modes_text(c.modes, body)}" for c in s.vehicles]
    v = View(verdict="Vehicle model with its HIS: " + " · ".join(lines))
    for c in s.vehicles:
        rows = [[r.mode, r.unit or DASH, sci(r.conventional), sci(r.with_his), sci(r.ratio, 3)]
                for r in c.modal_stiffness]
        if rows:
            v.tables.append(Table(f"{c.label or c.name}: quasi-static modal stiffness",
                                  ["mode", "unit", "conventional", "with HIS", "ratio"], rows,
                                  "ratio: with the HIS over the conventional car"))
        ratio = {r.mode: num(r.ratio) for r in c.modal_stiffness}
        said = ", ".join(f"{m} ×{sci(ratio[m], 3)}" for m in ("roll", "pitch", "warp") if ratio.get(m))
        v.findings.append(("Predicted by the model", f"{c.label or c.name}: the HIS changes the quasi-static "
                           f"stiffness {said}; {_modes_text(c.modes, body)}."))
    return v


def view_ride(s: RideResult, name: str) -> View:
    """`his ride`: the weighted accelerations, tyre loads and travel with the HIS and without."""
    where = f"{(s.road.label if s.road else None) or 'a road'} at {sci(s.speed_m_s)} m/s"
    rows = [[r.metric, r.unit or DASH, r.weighting or "", sci(r.rms_his), sci(r.rms_conventional),
             sci(r.change_pct, 3)] for r in s.rms]
    v = View(verdict=f"Ride on {where}: RMS values with the HIS and without")
    cols = ["metric", "unit", "weighting", "with HIS", "conventional", "change (%)"]
    v.tables.append(Table(f"Ride on {where}", cols, rows,
                          "weighting: ISO 2631-1 (W_k bounce, W_e roll, pitch); tyre load over static load"))
    first = next((r for r in s.rms if r.metric.endswith("_weighted")), None)
    if first:
        v.findings.append(("Predicted by the model", f"ride on {where}: {first.metric} "
                           f"{sci(first.rms_his)} {first.unit} with the HIS, {sci(first.rms_conventional)} "
                           "without."))
    return v


def view_predict(s: PredictResult, name: str) -> View:
    if s.kind == "vehicle":
        return view_vehicle(s, name)
    mc, arr = s.setup.mass_config, s.setup.arrangement
    setup = f"mass config {mc if mc is not None else DASH}, {arr or DASH}"
    ps = ", ".join(bar(p) for p in s.setup.mean_pressures_Pa if p is not None)
    setups = s.by_pressure()
    lines = [f"{bar(p)}: {_modes_text(m)}" for p, m in setups]
    v = View(verdict=f"Model prediction for {setup}: " + " · ".join(lines))
    v.key = [("mass config", str(mc or DASH)), ("arrangement", arr or DASH),
             ("mean pressure (gauge)", ps or DASH)]
    compared = [c.label for c in s.configs or [] if c.label]
    if len(compared) > 1:  # several configs: the side-by-side table is modes.md, under the tables
        v.key.append(("configs compared", ", ".join(compared) + f" (the modes here are {compared[0]}'s)"))
    rows = [[bar(p), m.name, sci(m.frequency_Hz, 4), sci(m.omega_n_rad_s, 4), sci(m.zeta, 3)]
            for p, ms in setups for m in ms]
    if rows:
        v.tables.append(Table("Modes of the model",
                              ["mean pressure", "mode", "f (Hz)", "ω_n (rad/s)", "ζ (–)"], rows,
                              "ζ: damping ratio of the mode"))
    v.findings.append(("Predicted by the model", f"{setup}: " + " · ".join(lines) + "."))
    return v


def view_vehicle_free(s: VehicleFitFreeResult, name: str) -> View:
    """`his fit-free` on a vehicle: each valve group's Theory 1 k_v and the recordings' body modes."""
    t1 = s.theory1
    groups = {g: kv(k) + (f" ± {kv9(t1.stderr.get(g), 2)} × 10⁹" if num(t1.stderr.get(g)) is not None else "")
              for g, k in t1.k_v.items()}
    v = View(verdict="Theory 1 from the free vibration of a vehicle: " + (", ".join(
        f"{g} k_v = {val}" for g, val in groups.items()) or DASH) + " (± one standard error).")
    v.key = [("vehicle", s.vehicle or DASH), ("inputs", ", ".join(s.files) or DASH),
             *((f"k_v of {g}", val) for g, val in groups.items()),
             *((f"k_v of {g} in the config", kv(c)) for g, c in (t1.config_k_v or {}).items()),
             ("damping ratios fitted", ", ".join(u.rsplit(":", 1)[-1] for u in t1.modes_used) or DASH)]
    rows = [[r.file or DASH, n, str(m.n_events), f"{sci(m.omega_n_rad_s, 4)} ± {sci(m.omega_n_std, 2)}",
             f"{sci(m.zeta, 3)} ± {sci(m.zeta_std, 2)}"] for r in s.recordings for n, m in r.modes.items()]
    if rows:
        v.tables.append(Table("Body modes fitted to the decays (± standard error)",
                              ["recording", "mode", "events", "ω_n (rad/s)", "ζ (–)"], rows))
    v.notes = s.all_warnings()
    v.findings.append(("Fitted", "valve loss coefficients by Theory 1 from free vibration: "
                                 + (", ".join(f"{g} {val}" for g, val in groups.items()) or DASH) + "."))
    return v


def view_fit_free(s: FitFreeResult, name: str) -> View:
    if isinstance(s, VehicleFitFreeResult):
        return view_vehicle_free(s, name)
    t1, calib = s.theory1, s.calibration or FitReportSummary()
    cyl = kv(t1.k_v_cyl) + (f" ± {kv9(t1.k_v_cyl_se, 2)} × 10⁹" if num(t1.k_v_cyl_se) is not None else "")
    v = View(verdict=f"Theory 1 from free vibration: cylinder valves k_v,cyl = {cyl} (± one standard error).")
    v.key = [("arrangement", s.setup.arrangement or DASH),
             ("mean pressure (gauge)", bar(s.setup.mean_pressure_Pa)),
             ("inputs", ", ".join(s.files) or DASH), ("k_v,cyl (joint over mass configs)", cyl),
             ("k_v,acc (joint)", kv(t1.k_v_acc) + (f" ± {kv9(t1.k_v_acc_se, 2)} × 10⁹"
                                                   if num(t1.k_v_acc_se) is not None else ""))]
    if t1.config_kv:
        v.key.append(("k_v,cyl / k_v,acc in the config", f"{kv(t1.config_kv[0])} / {kv(t1.config_kv[1])}"))
    for k, val in calib.params.items():
        v.key.append((f"calibrated {k}", qty(val, unit_of(k), 5) + _pm(num(calib.stderr.get(k)))))
    if t1.per_mass_config:
        v.tables.append(Table("Theory 1 per mass config", ["mass config", "k_v,cyl (10⁹ kg s⁻¹ m⁻⁴)",
                                                           "k_v,acc (10⁹ kg s⁻¹ m⁻⁴)"],
                              [[mc, kv9(f.k_v_cyl), kv9(f.k_v_acc)] for mc, f in t1.per_mass_config.items()]))
    modes = [(str(r.mass_config), n, m) for r in s.recordings for n, m in r.modes.items() if m.n_events]
    if modes:
        v.tables.append(Table("Modes fitted to the decays (mean over events ± standard error)",
                              ["mass config", "mode", "events", "ω_n (rad/s)", "ζ (–)"],
                              [[mc, n, str(m.n_events),
                                f"{sci(m.omega_n_rad_s, 4)} ± {sci(m.omega_n_sem, 2)}",
                                f"{sci(m.zeta, 3)} ± {sci(m.zeta_sem, 2)}"] for mc, n, m in modes]))
    warnings = s.all_warnings()
    v.notes = warnings + [w for w in calib.warnings if w not in warnings]
    src = ", ".join(s.files) if len(s.files) <= 2 else f"{len(s.files)} recordings"
    v.findings.append(("Fitted", f"cylinder-valve loss coefficient k_v,cyl = {cyl} by Theory 1 from free "
                                 f"vibration ({src or DASH})."))
    v.warn_imports({r.file or DASH: r.import_warnings for r in s.recordings})
    return v


def view_fit_forced(s: FitForcedResult, name: str) -> View:
    t2, t1, free = s.theory2, s.theory1, s.free_fit or FitReportSummary()
    digits = apart(*t2.ci) if t2.ci else 4
    ci = (f" (95 % interval {kv9(t2.ci[0], digits)}–{kv9(t2.ci[1], digits)} × 10⁹)" if t2.ci else "")
    fit = (f"joint fit over {len(s.recordings)} sweeps" if s.joint is not None
           else f"{len(s.recordings)} sweep(s)")
    word, _, why = (t2.verdict or "ok").partition(": ")
    said = {"misfit": f" Model misfit: {why}.", "unusable": f" Unusable: {why}."}.get(word, "")
    k = kv(t2.k_v, digits)
    v = View(verdict=f"Theory 2 (Eq. 8, {fit}): k_v = {k}{ci}; ε = {eps(t2.epsilon)} against "
                     f"{eps(t2.epsilon_noise)} from noise alone.{said}",
             tone={"ok": "ok", "misfit": "warn", "unusable": "bad"}.get(word, "info"))
    v.key = [("model", s.model or DASH), ("Theory 2 k_v", k + ci),
             ("Theory 2 ε (Eq. 8)", eps(t2.epsilon)),
             ("Theory 1 k_v (for comparison)", kv(t1.k_v)), ("Theory 1 ε", eps(t1.epsilon)),
             ("ε from measurement noise alone", eps(t2.epsilon_noise))]
    for k, val in free.params.items():
        v.key.append((f"fitted {k}", qty(val, unit_of(k), 5) + _pm(num(free.stderr.get(k)))))
    if s.recordings:
        v.tables.append(Table("Per sweep", ["recording", "setup", "Theory 2 k_v (10⁹ kg s⁻¹ m⁻⁴)",
                                            f"Theory 2 ε ({EPS_LABEL})", f"Theory 1 ε ({EPS_LABEL})"],
                              [[r.file or DASH, r.setup or DASH, kv9(r.k_v), eps(r.epsilon, unit=False),
                                eps(r.theory1.epsilon if r.theory1 else None, unit=False)]
                               for r in s.recordings],
                              "ε: Eq. 8 error of the transmissibility magnitudes; Theory 1 uses the "
                              "config's k_v."))
    warnings = s.all_warnings()
    v.notes = warnings + [w for w in free.warnings if w not in warnings]
    v.findings.append(("Fitted", f"valve loss coefficient k_v = {k}{ci} by Theory 2 "
                                 f"({s.model or 'model'}"
                                 f", {fit}); ε = {eps(t2.epsilon)}, noise alone {eps(t2.epsilon_noise)}."
                                 + said))
    v.warn_imports({r.file or DASH: r.import_warnings for r in s.recordings})
    return v


TONE = {"named": "ok", "none": "ok", "partial": "warn", "ambiguous": "warn", "unexplained": "bad"}


def _named_effect_text(s: DiagnosisResult, name: str) -> str:
    """An effect with its values in the verdict's terms (e.g. a stiffness), and how well the fit pinned it."""
    label = name if name.startswith("recalibrate:") else name.replace("_", " ")  # a key stays a key
    text = f"{label}: {effect_text(s, name, lambda p: params_text(p, name))}"
    c = next((c for c in s.candidates if c.name == name and c.accepted), None)
    if c is not None:
        rel = [_value_pm(k, val, se, unit_of(k, name))
               for k, val in c.fit_params.items() if val and (se := _stderr(s, c, name, k)) is not None]
        if rel and set(c.fit_params) != set(s.effects.get(name, {})):
            whole = ", the model's own error included" if s.stderr else ""
            text += f" (fitted as {', '.join(rel)}, ± one standard error{whole})"
    return text


def _value_pm(k: str, val: float, se: float, unit: str) -> str:
    """`k value ± se`: in per cent of the value, or absolute where the error exceeds the value (a value
    at its null or limit, e.g. a thermal rate of 1e-14 ± 0.9 1/s, is not "± 5e13 %")."""
    if abs(se) <= abs(val):
        return f"{k} {qty(val, unit)} ± {100 * abs(se / val):.2g} %"
    return f"{k} {qty(val, unit)} ± {qty(abs(se), unit)}"


def _stderr(s: DiagnosisResult, c: CandidateSummary, name: str, k: str) -> float | None:
    """The final fit's whole standard error of `name`'s `k` (noise and model), else the candidate's."""
    key = f"{c.key or name}.{k}"
    if key in s.stderr:
        return s.stderr[key].total
    return c.stderr.get(k, c.stderr.get(f"{name}.{k}"))


def _why_not_named(c: CandidateSummary, s: DiagnosisResult) -> str:
    if c.name in s.named_effects:
        return "named"
    if c.reasons:
        return "; ".join(c.reasons)
    if c.accepted and (c.key or c.name) in (s.ambiguous or []):
        rivals = ", ".join(set(s.ambiguous or []) - {c.key or c.name})
        return f"passed every test, but explains the data as well as {rivals}"
    if c.accepted and s.named_effects:
        best = [n for n in s.named_effects if any(o.name == n and o.step == c.step for o in s.candidates)]
        return (f"passed every test at step {c.step}, but {', '.join(best or s.named_effects)} explained "
                "the data better and was added instead")
    if c.accepted:
        return "passed every test, but the remaining gap was at the noise level"
    return "not accepted (no reason recorded)"


def view_diagnose(s: DiagnosisResult, name: str) -> View:
    where = "held-out sweeps" if s.held_out else "all sweeps (none held out: scored on the fitted data)"
    gap = (f"ε on the {where}: {eps(s.epsilon_before)} → {eps(s.epsilon_after)}"
           + (f" (noise alone: {eps(s.epsilon_noise)})" if s.epsilon_noise is not None else ""))
    named = list(s.effects) or s.named_effects  # as the result keys them: a second fault `name:channel`
    head = outcome_sentence(s, "; ".join(_named_effect_text(s, n) for n in named))
    v = View(verdict=head + " " + gap + ".",
             tone=TONE.get(s.outcome or "", "info"), lead_figures=("residual", "overlay"),
             hide_tables=("candidates.md",))
    v.key = [("outcome", OUTCOME_WORDS.get(s.outcome or "", s.outcome or DASH)),
             ("named effects", "; ".join(_named_effect_text(s, n) for n in named) or "none"),
             ("k_v (refitted with the effects)", kv(s.k_v)),
             (f"ε before → after ({'held-out' if s.held_out else 'fitted'} data)",
              f"{eps(s.epsilon_before)} → {eps(s.epsilon_after)}")]
    if s.epsilon_noise is not None:
        v.key.append(("ε from measurement noise alone", eps(s.epsilon_noise)))
    red0, red1 = s.reduced_chi2_test_before, s.reduced_chi2_test_after
    if red0 is not None:
        v.key.append((f"reduced χ² ({'held-out' if s.held_out else 'fitted'} data), before → after",
                      f"{sci(red0)} → {sci(red1)} (1 = noise level)"))
    if s.hold_out:
        v.key.append(("data split", s.hold_out))
    if s.remainder_text:
        v.key.append(("where the gap remains", s.remainder_text))
    for r in s.remainder:
        v.key.append(("remaining gap", f"{r.setup or DASH}, {r.channel or DASH}, {r.band_text or DASH}: "
                                       f"reduced χ² {sci(r.reduced_chi2)}"))
    if s.recommendation:
        v.key.append(("next experiment", s.recommendation))
    if s.config_out:
        v.key.append(("updated config", s.config_out))
    v.notes = list(s.warnings)
    if s.candidates:
        v.tables.append(_candidate_table(s))
    data = "held-out" if s.held_out else "fitted (nothing held out)"
    sure = f"ε on the {data} data {eps(s.epsilon_before)} → {eps(s.epsilon_after)}"
    if s.epsilon_noise is not None:
        sure += f", noise alone {eps(s.epsilon_noise)}"
    if red0 is not None and red1 is not None:
        sure += f"; residuals {sci(red0)}× → {sci(red1)}× the noise level"
    best = [c for c in s.candidates if c.name in s.named_effects and c.delta_aicc is not None]
    if best:
        sure += "; ΔAICc " + ", ".join(f"{sci(c.delta_aicc)}" for c in best)
    updated = "use the updated config" + (f" {s.config_out}" if s.config_out else "")
    nxt = s.recommendation or {"named": updated,
                               "none": "nothing to add to the model"}.get(s.outcome or "", "")
    v.findings.append(("Diagnosed", f"{head} How sure: {sure}."
                       + (f" Next: {nxt}." if nxt else "")))
    v.warn_imports(s.import_warnings)
    return v


def _candidate_table(s: DiagnosisResult) -> Table:
    cols = ["step", "candidate effect", "fitted values", f"ε ({EPS_LABEL})", "ΔAICc", "LM score", "LR", "p",
            "named?", "why (not)"]
    rows = []
    for c in s.candidates:
        rows.append([str(c.step if c.step is not None else DASH), c.name, params_text(c.params, c.name),
                     eps(c.epsilon, unit=False), sci(c.delta_aicc), sci(c.lm_score), sci(c.lrt),
                     sci(c.p_value, 2),
                     "yes" if c.name in s.named_effects else "no", _why_not_named(c, s)])
    return Table("Candidate effects, in the order screened", cols, rows, LEGEND.format(eps=EPS_LABEL))


def view_other(summary: Result) -> View:
    items = [(k, str(val)) for k, val in summary.scalars()][:30]
    return View(verdict=f"Output of `{summary.command}` (a command this report does not know).", key=items)


VIEWS = {"predict": (PredictResult, view_predict),
         "fit-free": ((FitFreeResult, VehicleFitFreeResult), view_fit_free),
         "fit-forced": (FitForcedResult, view_fit_forced), "diagnose": (DiagnosisResult, view_diagnose),
         "ride": (RideResult, view_ride)}


def folder_view(folder: OutputFolder) -> View:
    """The view of one folder; a summary of an unexpected shape gives what it can.  Synthetic inputs are
    said beside the verdict and in each finding."""
    cls, fn = VIEWS.get(folder.section, (None, None))
    if fn is None or not isinstance(folder.summary, cls):
        return view_other(folder.summary)
    try:
        v = fn(folder.summary, folder.rel)
    except (TypeError, ValueError, AttributeError, KeyError, IndexError):  # a shape nobody foresaw
        return view_other(folder.summary)
    origin = data_origin(folder.summary)
    if origin in ("synthetic", "partly synthetic"):
        files = [i.file for i in folder.summary.provenance.inputs if i.synthetic]
        v.synthetic = (f"{origin.capitalize()} data: {len(files)} of {len(folder.summary.provenance.inputs)} "
                       "input(s) are from the virtual rig (their recordings say synthetic), not measured.")
        v.findings = [(g, f"{t} [{origin} data]") for g, t in v.findings]
    return v


def data_origin(summary: Result) -> str | None:
    """"synthetic", "partly synthetic" or "measured" by what the inputs say (provenance: a recording's
    `synthetic` root attribute, a CSV's `# synthetic:` line); None for a result without inputs (a model
    prediction)."""
    inputs = summary.provenance.inputs if summary.provenance else []
    if not inputs:
        return None
    n = sum(bool(i.synthetic) for i in inputs)
    return "measured" if n == 0 else "synthetic" if n == len(inputs) else "partly synthetic"


def provenance_view(p: Provenance | None) -> tuple[list[tuple[str, str]], list[tuple[str, str]]]:
    """(label, value) items of a provenance record, and its inputs as (file, sha256)."""
    if p is None:
        return [], []
    items = []
    if p.version is not None:
        items.append(("software", f"{p.software or 'hiscli'} {p.version}"))
    env = [f"{k} {v}" for k, v in (("python", p.python), ("numpy", p.numpy), ("scipy", p.scipy))
           if v is not None]
    if env:
        items.append(("environment", ", ".join(env)))
    if p.created:
        items.append(("created", p.created))
    if p.command_line is not None:
        items.append(("command line", shlex.join(p.command_line) if isinstance(p.command_line, list)
                      else p.command_line))
    if p.config is not None:
        items += [("config", str(p.config.file)), ("config sha256", p.config.sha256 or DASH)]
        if p.config.resolved_sha256:
            items.append(("resolved config sha256", p.config.resolved_sha256))
    return items, [(str(i.file), str(i.sha256)) for i in p.inputs]


def config_file(summary: Result) -> str | None:
    """The rig config a result came from (its provenance), if recorded."""
    p = summary.provenance
    return None if p is None or p.config is None or p.config.file is None else str(p.config.file)


def gist(folder: OutputFolder) -> str:
    """One line for the table of contents and the command's stdout."""
    v = folder_view(folder)
    return v.verdict if len(v.verdict) <= 100 else v.verdict[:99] + "…"


GROUPS = ("Fitted", "Diagnosed", "Predicted by the model")


def _span(values: list[float], notes: list[str], unit: bool) -> str:
    """One k_v, or the range of several, in 10⁹ kg s⁻¹ m⁻⁴ (the unit said if `unit`); the count and `notes`
    in brackets."""
    lo, hi = kv9(min(values)), kv9(max(values))
    notes = ([f"{len(values)} fits"] if len(values) > 1 else []) + notes
    return (f"{lo}" + (f"–{hi}" if lo != hi else "") + " × 10⁹" + (f" {KV_UNIT}" if unit else "")
            + (f" ({', '.join(notes)})" if notes else ""))


def _kv_fits(folders: list[OutputFolder]) -> list[tuple[str, Result, float, bool, str]]:
    """(Theory, result, k_v, misfit, data origin) of each fit-free and fit-forced result with a usable k_v."""
    out = []
    for f in folders:
        s = f.summary
        if isinstance(s, FitFreeResult):
            what, k, verdict = "Theory 1 k_v,cyl", s.theory1.k_v_cyl, s.theory1.verdict or ""
        elif isinstance(s, FitForcedResult):
            what, k, verdict = "Theory 2 k_v", s.theory2.k_v, s.theory2.verdict or ""
        else:
            continue
        if num(k) is not None and not verdict.startswith("unusable"):
            out.append((what, s, k, verdict.startswith("misfit"), data_origin(s) or "measured"))
    return out


def conclusions(folders: list[OutputFolder]) -> list[str]:
    """What the tree shows, for the page's title: Theory 1 and Theory 2 k_v (one value or their range, per
    data origin when measured and synthetic data mix; an unusable fit left out; model misfits and import
    warnings counted), the diagnoses' outcomes, and whether the data are synthetic."""
    origins = {data_origin(f.summary) for f in folders} - {None}
    fits = _kv_fits(folders)
    out: list[str] = []
    for what in dict.fromkeys(fit[0] for fit in fits):
        parts = []
        for origin in sorted({fit[4] for fit in fits if fit[0] == what}):
            group = [fit for fit in fits if fit[0] == what and fit[4] == origin]
            misfit = sum(fit[3] for fit in group)
            warned = sum(any(r.import_warnings for r in fit[1].recordings) for fit in group)
            one = len(group) == 1
            notes = ([("a model misfit" if one else f"{misfit} model misfits")] if misfit else []) + (
                [("import warnings" if one else f"{warned} with import warnings")] if warned else [])
            parts.append(_span([fit[2] for fit in group], notes, unit=not out and not parts)
                         + (f" on {origin} data" if len(origins) > 1 else ""))
        out.append(f"{what} " + ", ".join(parts))
    diags = _of(folders, DiagnosisResult)
    if diags:
        said = [OUTCOME_WORDS.get(s.outcome or "", s.outcome or DASH)
                + (": " + ", ".join(n.replace("_", " ") for n in s.named_effects) if s.named_effects else "")
                for s in diags]
        counts = {w: said.count(w) for w in dict.fromkeys(said)}
        out.append(("diagnosis " if len(diags) == 1 else f"{len(diags)} diagnoses: ")
                   + "; ".join(w if c == 1 else f"{w} ×{c}" for w, c in counts.items()))
    if origins & {"synthetic", "partly synthetic"}:
        out.append("synthetic data (virtual rig)" if origins <= {"synthetic"}
                   else "synthetic (virtual rig) and measured data")
    return out


def _of(folders: list[OutputFolder], cls: type) -> list:
    return [f.summary for f in folders if isinstance(f.summary, cls)]


def headline(views: list[tuple[OutputFolder, View]]) -> list[tuple[str, list[tuple[str, str, str, str]]]]:
    """The findings of the tree by group (fitted, diagnosed, predicted): (group, [(anchor, folder, tone,
    text)])."""
    out: dict[str, list[tuple[str, str, str, str]]] = {}
    for f, v in views:
        for group, text in v.findings:
            out.setdefault(group, []).append((f.anchor, f.rel, v.tone, text))
    return sorted(out.items(), key=lambda g: GROUPS.index(g[0]) if g[0] in GROUPS else len(GROUPS))


def figure_order(figures: list[Path], lead: tuple[str, ...]) -> list[Path]:
    """The lead figures first (by prefix, in the given order), then the rest as found."""
    def rank(p: Path) -> int:
        return next((i for i, pre in enumerate(lead) if p.name.startswith(pre)), len(lead))
    return sorted(figures, key=rank)
