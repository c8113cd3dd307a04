"""The diagnosis workflow: data in, a decision and its evidence out (`his diagnose` is a thin layer on it)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from hiscli.diagnosis.data import DiagnosisData, ModalTarget, describing_change, hold_out
from hiscli.diagnosis.diagnostics import (
    amplitude_dependence,
    distortion,
    peak_table,
    remainder,
    residual_map,
    zeta_amplitude_trend,
)
from hiscli.diagnosis.effects import library
from hiscli.diagnosis.instruments import (
    delay_candidate,
    phase_checks,
    phase_delay_fault,
    polarity_candidate,
    polarity_flips,
)
from hiscli.diagnosis.outcomes import REMAINDER_RED_CHI2, closes, gap_threshold
from hiscli.diagnosis.recalibration import non_effect_candidates, superseded
from hiscli.diagnosis.selection import SelectionResult, Selector, effect_name
from hiscli.diagnosis.unseen import unseen_misses
from hiscli.errors import InputError

if TYPE_CHECKING:
    from hiscli.config.schema import RigConfig

NO_HOLD_OUT_RED_CHI2 = 10.0  # nothing held out: a fitted-data gap below this is the noise (an unchecked σ)
DENSE_POINTS = 200  # model curves for the overlays and the peak table (0.1 Hz apart over 0.25–20 Hz)
SEPARATING = {  # the experiment that tells two look-alike effects apart
    frozenset(
        {"coulomb_friction", "valve_nonlinearity"}
    ): "free decays at several push strengths, or sweeps at a smaller drive amplitude (friction damps "
    "small motions more; blow-off only acts at large flows)",
    frozenset(
        {"top_mount_compliance", "gas_polytropic"}
    ): "sweeps at another mean pressure (the gas index scales with the gas stiffness, the mount does not)",
    frozenset(
        {"gas_polytropic", "fluid_compliance"}
    ): "sweeps at another mean pressure, or the anti-synchronous arrangement",
    frozenset(
        {"top_mount_compliance", "valve_nonlinearity"}
    ): "a second drive amplitude (the mount is amplitude-independent, the valve law is not)",
    frozenset(
        {"gas_polytropic", "gas_volume"}
    ): "sweeps over a wider range of mean pressures, or at a second drive amplitude: a gas index and a gas "
    "volume change the gas stiffness n·p/V alike, and part only in how V follows the mean pressure from the "
    "precharge and in the gas law's curvature; the circuit pressures tell one circuit's lost gas from both",
    frozenset(
        {"coulomb_friction", "gas_polytropic"}
    ): "free decays at several push strengths, or sweeps at a smaller drive amplitude (friction damps "
    "small motions more; a gas index acts alike at every amplitude)",
    frozenset(
        {"roll_inertia", "sprung_mass"}
    ): "free decays in the sweeps' own mass configuration (its bounce frequency follows the sprung mass, its "
    "roll frequency the roll inertia), or the body weighed and its roll inertia measured apart",
}


def separating_experiment(a: str, b: str) -> str:
    def kind(name: str) -> str:  # a declared gas volume or mass property, whichever circuit or mass config
        last = name.rsplit(".", 1)[-1]
        if name.endswith("accumulator.gas_volume") or (name.startswith("recalibrate:mass_configs.")
                                                      and last in ("roll_inertia", "sprung_mass")):
            return last
        return name

    return SEPARATING.get(
        frozenset({kind(a), kind(b)}), "a sweep at a second drive amplitude and at another mean pressure"
    )


@dataclass
class Diagnosis:
    outcome: str
    named: list[str]
    selection: SelectionResult
    library: dict  # candidate key -> candidate (the selector's, with any found from the phase)
    data: DiagnosisData
    hold_out_note: str
    residual_before: pd.DataFrame
    residual_after: pd.DataFrame
    peaks: pd.DataFrame
    distortion: pd.DataFrame
    zeta_trend: pd.DataFrame
    curves: dict  # 'measured' / 'nominal' / 'augmented': per sweep, dense model curves
    dense_f: np.ndarray
    config_after: object
    recommendation: str = ""
    warnings: list[str] = field(default_factory=list)
    effects: dict = field(default_factory=dict)  # named effect -> its parameters as in specs/effects.md
    homogeneity: pd.DataFrame = field(default_factory=pd.DataFrame)  # sweeps at two drive amplitudes
    modal: pd.DataFrame = field(default_factory=pd.DataFrame)  # free decays: measured vs model modes
    remainder: list = field(default_factory=list)  # partial/unexplained: where the gap sits, largest first
    phase: list = field(default_factory=list)  # polarity and delay per output from complex data
    polarity: list = field(default_factory=list)  # sprung channels: χ² as recorded vs with the sign flipped
    unseen: list = field(default_factory=list)  # decay modes no held-out sweep checks, off the model

    @property
    def named_effects(self) -> list[str]:
        """The names of specs/effects.md in the order added (an instrument's channel is in its params)."""
        return [effect_name(self.library[n]) for n in self.named]

    def candidates_table(self) -> pd.DataFrame:
        rows = []
        for c in self.selection.candidates:
            d = c.as_dict()
            rows.append(
                {
                    "step": d["step"],
                    "candidate": d["key"],
                    "params": ", ".join(f"{k}={v:.4g}" for k, v in d["params"].items()),
                    "lm_score": d["lm_score"],
                    "lrt": d["lrt"],
                    "p_value": d["p_value"],
                    "delta_aicc": d["delta_aicc"],
                    "chi2_test_red": d["chi2_test"] / self.n_test,
                    "epsilon_test": d["epsilon"],
                    "accepted": d["accepted"],
                    "why_not": "; ".join(d["reasons"]),
                }
            )
        return pd.DataFrame(rows)

    @property
    def n_test(self) -> int:
        return max(sum(self.data.frf[i].outputs().size for i in self.data.indices("test")), 1)

    def to_markdown(self, figures: dict[str, str]) -> str:
        """report.md: the data, what disagreed, the model-free hints, the candidates and the decision (in
        the words of `results`, from the typed result), the measurement chain, warnings and figures."""
        from hiscli.diagnosis.results import DiagnosisResult, recommendation_sentence

        result = DiagnosisResult.from_diagnosis(self, "")
        lines = self._md_disagreed() + self._md_hints()
        lines += ["## Candidates", "", self.candidates_table().to_markdown(index=False, floatfmt=".4g"), ""]
        lines += ["## Decision", ""] + self._md_decision(result) + self._md_chain()
        if result.recommendation:
            lines += ["", recommendation_sentence(result)]
        for w in self.warnings:
            lines.append(f"\n> warning: {w}")
        if figures:
            lines += ["", "## Figures", ""] + [f"![{k}]({v})" for k, v in figures.items()]
        return "\n".join(lines) + "\n"

    def _md_decision(self, result) -> list[str]:
        """The decision: the outcome, each named effect, how far the held-out error fell, why."""
        from hiscli.diagnosis.results import effect_text, outcome_sentence, reason_sentence

        s, lines = self.selection, [outcome_sentence(result)]
        if self.outcome in ("named", "partial"):
            lines += [""] + [f"- **{n}**: {effect_text(result, n)}" for n in result.effects] + [""]
            lines.append(
                f"Held-out ε fell from {s.epsilon_before:.3g} to {s.epsilon_after:.3g} "
                f"({100 * (1 - s.epsilon_after / s.epsilon_before):.0f} % smaller); "
                f"held-out reduced χ² from {s.reduced_chi2_test_before:.3g} to "
                f"{s.chi2_test_after / self.n_test:.3g}."
            )
        why = reason_sentence(result)
        if why:
            lines += ["", f"**Partial**: {why}" if self.outcome == "partial" else why]
        return lines

    def _md_disagreed(self) -> list[str]:
        """The data, and where the calibrated baseline disagrees with them."""
        s = self.selection
        lines = [f"# Diagnosis: **{self.outcome}**", ""]
        from hiscli.analysis.frf import unique_labels

        setups = ", ".join(
            f"{lab} ({sp})" for lab, sp in zip(unique_labels(self.data.frf), self.data.split, strict=True)
        )
        lines += [
            f"Data: {len(self.data.frf)} stepped-sine sweep(s): {setups}; "
            f"{len(self.data.decays)} free-decay recording(s). {self.hold_out_note}.",
            "",
        ]
        lines += [f"> import warning ({file}): {w}\n" for file, ws in self.data.import_warnings().items()
                  for w in ws]
        red = s.reduced_chi2_test_before
        lines += [
            "## What disagreed",
            "",
            f"The calibrated baseline (k_v = {s.baseline_state.k_v / 1e9:.4g}e9 kg s⁻¹ m⁻⁴, gas law as a "
            f"describing function at each sweep's drive amplitude) leaves a held-out reduced χ² of "
            f"{red:.3g} (1 is the measurement noise; a gap is practical above "
            f"{gap_threshold(s.n_test):.3g}).",
            f"Eq. 8 on the held-out sweeps: ε = {s.epsilon_before:.3g}"
            + (f", of which noise explains {s.epsilon_noise:.3g}." if s.epsilon_noise else "."),
            "",
        ]
        worst = (
            self.residual_before.melt(
                id_vars=["setup", "amplitude_mm", "split", "channel"], var_name="band", value_name="r2"
            )
            .dropna()
            .sort_values("r2", ascending=False)
            .head(4)
        )
        if s.gap:
            lines.append("Largest noise-normalised residuals (mean r², before):")
            lines += [
                f"- {w.setup} (±{w.amplitude_mm:.3g} mm), {w.channel}, {w.band}: {w.r2:.3g}"
                for w in worst.itertuples()
            ]
            lines.append("")
        if not self.peaks.empty:
            big = self.peaks.reindex(
                self.peaks.frequency_shift_pct.abs().sort_values(ascending=False).index
            ).head(3)
            lines.append("Largest resonance shifts (measured against the baseline):")
            lines += [
                f"- {p.setup}, {p.channel}: {p.f_measured_Hz:.3g} Hz vs {p.f_model_Hz:.3g} Hz "
                f"({p.frequency_shift_pct:+.2g} %), peak {p.magnitude_error_pct:+.2g} %"
                for p in big.itertuples()
            ]
            lines.append("")
        if not self.modal.empty:
            worst = self.modal.loc[self.modal.z_before.abs().idxmax()]
            lines.append(
                f"Free decays (fitted with the sweeps): {len(self.modal)} modal values; the largest "
                f"baseline miss is {worst.setup} {worst['mode']} {worst.quantity}: "
                f"model {worst.baseline:.4g}, measured {worst.measured:.4g} ({worst.z_before:+.2g} σ)."
            )
            lines.append("")
        return lines

    def _md_hints(self) -> list[str]:
        """Model-free hints: distortion, ζ against amplitude, amplitude dependence."""
        lines = ["## Model-free hints", ""]
        if not self.distortion.empty:
            odd = self.distortion.groupby("series").thd_odd_pct.max()
            even = self.distortion.groupby("series").thd_even_pct.max()
            lines.append(
                "Harmonic distortion of the steps (largest band median): "
                + ", ".join(f"{k} odd {odd[k]:.2g} % / even {even[k]:.2g} %" for k in odd.index)
                + "."
            )
        if not self.zeta_trend.empty:
            for t in self.zeta_trend.itertuples():
                sig = "a significant" if t.p_value < 0.01 else "no significant"
                lines.append(
                    f"Free decay {t.recording} {t.mode}: {sig} trend of ζ with push amplitude "
                    f"(dζ/d ln A = {t.dzeta_dlnA:+.3g}, p = {t.p_value:.2g})."
                )
        if not self.homogeneity.empty:
            worst = self.homogeneity.sort_values("chi2_per_point", ascending=False).iloc[0]
            lines.append(
                f"Amplitude dependence ({worst.setup}, {worst.amplitudes_mm} mm): largest in "
                f"{worst.channel}, {worst.band}: |T| changes by {worst.mean_change_pct:+.2g} % "
                f"(χ²/point {worst.chi2_per_point:.3g}; 1 = linear within the noise)."
            )
        else:
            lines.append("Amplitude dependence: no setup was swept at two drive amplitudes.")
        lines.append("")
        return lines

    def _md_chain(self) -> list[str]:
        """The measurement chain from the complex data, and channels that look reversed."""
        lines: list[str] = []
        if self.phase:
            lines += ["", "Measurement chain from the complex data (phase error against the final model):"]
            for ph in self.phase:
                flip = "polarity reversed (180°)" if ph["polarity_reversed"] else "polarity as expected"
                lines.append(f"- {ph['output']}: {flip}; phase error {ph['rms_phase_error_deg']:.2g}° RMS, "
                             f"as a delay {1e3 * ph['delay_s']:.3g} ± {1e3 * ph['delay_se_s']:.2g} ms")
        for pol in self.polarity:
            if pol["reversed"]:
                lines.append(f"\n> warning: {pol['channel']} looks reversed in polarity: χ² "
                             f"{pol['chi2']:.3g} as recorded, {pol['chi2_flipped']:.3g} with it flipped")
        return lines


def load_inputs(
    paths: Sequence[Path], fmax_hz: float = 20.0, progress: Callable[[str], None] | None = None
) -> tuple[list, list, list, list[str], list]:
    """Sweeps (FRFData with their processed steps) and free decays from HDF5 files or CSVs."""
    from hiscli.analysis.decay import analyse_free_decay
    from hiscli.analysis.frf import FRF_KINDS, frf_from_recording, load_frf
    from hiscli.io.recording import read_recording

    frf, processed, decays, labels, modal, offsets = [], [], [], [], [], []
    for p in paths:
        p = Path(p)
        if progress:
            progress(f"reading {p.name}")
        if p.suffix.lower() == ".csv":
            frf.append(load_frf(p, fmax_hz, min_frequencies=0))
            processed.append(None)
            offsets.append(None)
            continue
        if p.suffix.lower() not in (".h5", ".hdf5"):
            raise InputError(str(p), "expected an .h5 recording or a transmissibility .csv")
        rec = read_recording(p)
        if rec.kind in FRF_KINDS:  # broadband: H1 with coherence weights, as fit-forced takes them
            frf.append(frf_from_recording(rec, str(p), fmax_hz))
            processed.append(frf[-1].processed if rec.kind == "stepped-sine" else None)
            if rec.kind == "stepped-sine":
                offsets.append(float(rec.sprung_sensor_offset_m))
        else:
            decays.append(analyse_free_decay(rec, str(p), skip_unusable=True))
            labels.append(p.stem)
            modal.append(ModalTarget.from_decay(rec, decays[-1]))
    if not frf:
        raise InputError(", ".join(map(str, paths)), "a diagnosis needs at least one stepped-sine sweep")
    for d in frf:
        if d.amplitude_m is None:
            raise InputError(d.source, "needs the drive amplitude (an amplitude_m meta line)")
    return frf, processed, decays, labels, modal, offsets


def run_diagnosis(
    cfg: RigConfig,
    paths: Sequence[Path],
    progress: Callable[[str], None] | None = None,
    fmax_hz: float = 20.0,
    jobs: int | None = None,
) -> Diagnosis:
    frf, processed, decays, dlabels, modal, offsets = load_inputs(paths, fmax_hz, progress)
    split, note = hold_out(frf)
    data = DiagnosisData(frf=frf, split=split, processed=processed, decays=decays, modal=modal,
                         offsets=offsets, describing=describing_change(cfg, frf))
    cands = [*superseded(library(cfg), cfg), *non_effect_candidates(cfg, data)]
    sel = Selector(cfg, data, cands, progress=progress, jobs=jobs)
    found = sel.run(start=reversed_channels(sel, frf))
    phase, found = phase_fault(sel, found, frf)
    warnings, recommendation = [f"left out {s}" for d in decays for s in d.skipped], ""
    no_test = "test" not in split
    if no_test:
        # nothing held out: a fit cannot be checked on data it has not seen, so nothing is named
        warnings.append("no sweep could be held out, so no effect can be named with confidence")
        if found.outcome != "none":
            found = unconfirmed(found, sel.library)
        recommendation = (
            "sweeps at two more mean pressures (or the other arrangement) so that whole sweeps "
            "can be held out, and a second drive amplitude"
        )
    if found.outcome == "ambiguous":
        amb = found.ambiguous
        if len(amb) >= 2:
            recommendation = separating_experiment(amb[0], amb[1])
        elif not recommendation:
            recommendation = "a second drive amplitude and another mean pressure"
    if found.outcome in ("unexplained", "partial"):
        recommendation = ("inspect the remainder's bands on the residual map; check the fixture's modes and "
                          "the sensors' calibration in those bands")
    unseen = unseen_misses(sel, found.state, data)
    warnings += [u.words for u in unseen]
    if unseen and not recommendation:
        mcs = ", ".join(sorted({str(u.mass_config) for u in unseen}))
        recommendation = (f"sweeps in mass config {mcs}, where the held-out data would test what its decays "
                          "say, or its sprung mass and roll inertia measured apart")
    if progress:
        progress("model curves and tables")
    base_cfg = found.baseline_state.config(cfg, sel.library)
    after_cfg = found.state.config(cfg, sel.library)
    modal_table = modal_comparison(data, sel.ev.modes(base_cfg), sel.ev.modes(after_cfg))
    before_curves = sel.curves(found.baseline_state, "all")
    after_curves = sel.curves(found.state, "all")
    dense_f = np.linspace(0.25, fmax_hz, DENSE_POINTS)
    jobs = [(st, i, dense_f) for st in (found.baseline_state, found.state) for i in range(len(frf))]
    dense = sel._map("dense_curve", jobs)  # in parallel: the describing functions at 200 points are slow
    nominal_dense, augmented_dense = dense[: len(frf)], dense[len(frf):]
    res_after = residual_map(data, after_curves)
    homog_after = amplitude_dependence(data, after_curves)
    open_gap = found.outcome in ("partial", "unexplained")
    rem = remainder(res_after, REMAINDER_RED_CHI2, homog_after) if open_gap else []
    return Diagnosis(
        outcome=found.outcome,
        named=list(found.named),
        selection=found,
        library=sel.library,
        data=data,
        hold_out_note=note,
        residual_before=residual_map(data, before_curves),
        residual_after=res_after,
        peaks=peak_table(data, nominal_dense, dense_f),
        distortion=distortion(processed, [d.label() for d in frf]),
        zeta_trend=zeta_amplitude_trend(decays, dlabels),
        curves={"nominal": nominal_dense, "augmented": augmented_dense},
        dense_f=dense_f,
        config_after=after_cfg,
        recommendation=recommendation,
        warnings=warnings,
        effects={n: sel.library[n].to_effect(found.state.effects[n]) for n in found.named},
        homogeneity=amplitude_dependence(data),
        modal=modal_table,
        remainder=rem,
        phase=phase,
        polarity=polarity_check(sel, found.state),
        unseen=unseen,
    )


def unconfirmed(found: SelectionResult, library: dict) -> SelectionResult:
    """Nothing held out: the model stays the baseline (ε and χ² after = before) and nothing is named.

    The gap is then judged on the fitted data, whose σ comes from the same run (a broadband run's coherence)
    and is checked by nothing: below `NO_HOLD_OUT_RED_CHI2` it is the noise level, `none`.  Above, the
    first named effect and the best other accepted one that also closes the gap (on the fitted data)
    become `ambiguous` (a candidate that leaves the gap open is no look-alike); if none closes it,
    `unexplained`."""
    base = replace(found, named=(), state=found.baseline_state, epsilon_after=found.epsilon_before,
                   chi2_test_after=found.chi2_test_before, ambiguous=(), ambiguous_keys=(), drop_test=())
    if found.reduced_chi2_test_before <= NO_HOLD_OUT_RED_CHI2:
        return replace(base, outcome="none")
    chi = {c.name: c.chi2_test for c in found.candidates if c.accepted}
    order = dict.fromkeys([*found.named[:1], *chi])
    keys = tuple(n for n in order if closes(chi.get(n, found.chi2_test_after), found.n_test))[:2]
    if not keys:
        return replace(base, outcome="unexplained")
    return replace(base, outcome="ambiguous", ambiguous_keys=keys,
                   ambiguous=tuple(effect_name(library[n]) for n in keys))


def _phase_rows(sel: Selector, state, frf) -> list[dict]:
    curves = sel.curves(state, "all")
    return phase_checks([np.column_stack([c.wheel_right, c.bounce, c.roll]) for c in curves],
                        [d.complex_values for d in frf], [d.omega for d in frf],
                        [sel.data.sigma(i) for i in range(len(frf))], [d.magnitude for d in frf])


def phase_fault(sel: Selector, found: SelectionResult, frf) -> tuple[list[dict], SelectionResult]:
    """Phase checks against the selected model; a wheel channel's delay (invisible in |T|) found there is
    named as `sensor_delay` with its channel, and the checks are repeated with it in the model.
    Returns the checks and the selection (with the delay named, if one was found)."""
    from hiscli.diagnosis.selection import CandidateScore

    rows = _phase_rows(sel, found.state, frf)
    fault = phase_delay_fault(rows)
    if fault is None or found.ambiguous:
        return rows, found
    cand = delay_candidate(fault["channel"])
    if cand.name in found.state.effects:
        return rows, found
    sel.library[cand.name] = cand
    state = found.state
    state = type(state)(state.k_v, {**state.effects, cand.name: {"delay": fault["delay"]}})
    named = (*found.named, cand.name)
    nan = float("nan")
    score = CandidateScore(
        name=cand.name, params={"delay": fault["delay"]}, k_v=state.k_v, chi2_train=found.chi2_train_after,
        chi2_test=found.chi2_test_after, epsilon_test=found.epsilon_after, lm=nan, lrt=nan, p_value=nan,
        delta_aicc=nan, at_bound=[], stderr={f"{cand.name}.delay": fault["delay_se"]}, accepted=True,
        reasons=[], step=len(named), effect=cand.effect)
    found = replace(found, state=state, named=named, candidates=(*found.candidates, score),
                    steps=(*found.steps, {"step": len(named), "added": cand.name, "from": "phase"}),
                    outcome={"none": "named", "unexplained": "partial"}.get(found.outcome, found.outcome))
    return _phase_rows(sel, state, frf), found


def reversed_channels(sel: Selector, frf) -> dict:
    """Channels recorded with their sign reversed, found before the selection (at the config's k_v), as
    polarity candidates to start the selection with (`instruments.polarity_flips`)."""
    from hiscli.diagnosis.instruments import SPRUNG
    from hiscli.diagnosis.selection import ModelState

    if sel.data.common_offset() is None:
        return {}
    base = ModelState(sel._config_kv())
    chi = sel.chi2(base, "all")
    mags, flipped_rows = {}, {}
    for ch in SPRUNG:
        c = polarity_candidate(ch)
        sel.library[c.name] = c
        flipped = ModelState(base.k_v, {c.name: {"gain": -1.0}})
        mags[ch] = (chi, sel.chi2(flipped, "all"))
        if mags[ch][1] < 0.1 * chi:  # |T| cannot tell left from right: the phase can
            flipped_rows[ch] = _phase_rows(sel, flipped, frf)
        del sel.library[c.name]
    start = {}
    for ch in polarity_flips(mags, _phase_rows(sel, base, frf), flipped_rows):
        c = polarity_candidate(ch)
        sel.library[c.name] = c
        start[c.name] = {"gain": -1.0}
    return start


def polarity_check(sel: Selector, state) -> list[dict]:
    """Each sprung channel with its sign flipped: magnitudes see it (bounce and roll·d swap places)."""
    from hiscli.diagnosis.instruments import SPRUNG

    gains = {n: c for n, c in sel.library.items() if getattr(c, "effect", "") == "sensor_gain"}
    rows = []
    chi = sel.chi2(state, "all")
    for n, c in gains.items():
        if c.channel not in SPRUNG or n in state.effects:
            continue
        flipped = sel.chi2(type(state)(state.k_v, {**state.effects, n: {"gain": -1.0}}), "all")
        rows.append({"channel": c.channel, "chi2": chi, "chi2_flipped": flipped,
                     "reversed": bool(flipped < 0.1 * chi)})
    return rows


def modal_comparison(data: DiagnosisData, before: list, after: list) -> pd.DataFrame:
    """Measured free-decay modes against the baseline and the augmented model, in units of σ."""
    rows = []
    for t, b, a in zip(data.modal, before, after, strict=True):
        for mode, vals in t.values.items():
            for q, v in vals.items():
                sig = t.sigma[mode][q]
                mb, ma = b.get(mode, {}).get(q, np.nan), a.get(mode, {}).get(q, np.nan)
                rows.append({"setup": t.label(), "mode": mode, "quantity": q, "measured": v, "sigma": sig,
                             "baseline": mb, "augmented": ma, "z_before": (mb - v) / sig,
                             "z_after": (ma - v) / sig})
    return pd.DataFrame(rows)
