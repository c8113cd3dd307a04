"""Each command's summary.json read into a small typed object: the one place the report knows the keys.

Every reader is defensive: a missing key or one of the wrong type becomes None or an empty list, so a
summary written by an older or newer hiscli still gives a page.  One `read_<command>` per command; a new
key a command writes is read here, and only here.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


def num(x: Any) -> float | None:
    """A finite number, or None."""
    if isinstance(x, bool) or not isinstance(x, int | float):
        return None
    x = float(x)
    return x if x == x and abs(x) != float("inf") else None


def _d(x: Any) -> dict:
    return x if isinstance(x, dict) else {}


def _l(x: Any) -> list:
    return x if isinstance(x, list) else []


def _s(x: Any) -> str | None:
    return x if isinstance(x, str) and x else None


def _strs(x: Any) -> list[str]:
    return [w for w in _l(x) if isinstance(w, str)]


def _nums(x: Any) -> dict[str, float | None]:
    return {str(k): num(v) for k, v in _d(x).items()}


@dataclass
class Mode:
    name: str
    omega_n: float | None  # rad/s
    frequency_hz: float | None
    zeta: float | None


def _modes(x: Any) -> list[Mode]:
    return [Mode(str(m.get("name", "?")), num(m.get("omega_n_rad_s")), num(m.get("frequency_Hz")),
                 num(m.get("zeta"))) for m in map(_d, _l(x)) if m]


@dataclass
class PredictSummary:
    mass_config: Any = None
    arrangement: str | None = None
    pressures_pa: list[float] = field(default_factory=list)  # gauge
    setups: list[tuple[float | None, list[Mode]]] = field(default_factory=list)  # (pressure, modes)
    modes: list[Mode] = field(default_factory=list)
    compared: list[str] = field(default_factory=list)  # `his predict A.yaml B.yaml`: the configs' labels


def read_predict(s: dict) -> PredictSummary:
    setup = _d(s.get("setup"))
    return PredictSummary(
        mass_config=setup.get("mass_config") if isinstance(setup.get("mass_config"), int | str) else None,
        arrangement=_s(setup.get("arrangement")),
        pressures_pa=[p for p in map(num, _l(setup.get("mean_pressures_Pa"))) if p is not None],
        setups=[(num(st.get("mean_pressure_Pa")), _modes(st.get("modes")))
                for st in map(_d, _l(s.get("setups"))) if st],
        modes=_modes(s.get("modes")),
        compared=[lab for lab in (_s(_d(c).get("label")) for c in _l(s.get("configs"))) if lab])


@dataclass
class Fit:
    """A FitReport (`as_dict`): parameter values with standard errors."""

    params: dict[str, float | None] = field(default_factory=dict)
    stderr: dict[str, float | None] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)


def _fit(x: Any) -> Fit:
    x = _d(x)
    return Fit(_nums(x.get("params")), _nums(x.get("stderr")), _strs(x.get("warnings")))


@dataclass
class MeasuredMode:
    """A mode fitted to free decays: mean over events, with its standard error (None if not known)."""

    mass_config: str
    name: str
    omega_n: float | None  # rad/s
    zeta: float | None
    omega_n_sem: float | None
    zeta_sem: float | None
    n_events: int | None


@dataclass
class FitFreeSummary:
    arrangement: str | None = None
    pressure_pa: float | None = None
    files: list[str] = field(default_factory=list)
    k_v_cyl: float | None = None  # kg s^-1 m^-4
    k_v_acc: float | None = None
    k_v_cyl_se: float | None = None
    k_v_acc_se: float | None = None
    config_k_v: tuple[float | None, float | None] | None = None  # (k_v,cyl, k_v,acc) the config holds
    per_mass_config: dict[str, tuple[float | None, float | None]] = field(default_factory=dict)  # cyl, acc
    warnings: list[str] = field(default_factory=list)
    calibration: Fit = field(default_factory=Fit)
    modes: list[MeasuredMode] = field(default_factory=list)


def _measured_modes(recordings: Any) -> list[MeasuredMode]:
    out = []
    for r in map(_d, _l(recordings)):
        for name, m in _d(r.get("modes")).items():
            m = _d(m)
            n = m.get("n_events")
            out.append(MeasuredMode(str(r.get("mass_config", "?")), str(name), num(m.get("omega_n_rad_s")),
                                    num(m.get("zeta")), num(m.get("omega_n_sem")), num(m.get("zeta_sem")),
                                    n if isinstance(n, int) and not isinstance(n, bool) else None))
    return out


def read_fit_free(s: dict) -> FitFreeSummary:
    setup, t1 = _d(s.get("setup")), _d(s.get("theory1"))
    se = _d(t1.get("stderr"))
    per = {str(mc): (num(_d(v).get("k_v_cyl")), num(_d(v).get("k_v_acc")))
           for mc, v in _d(t1.get("per_mass_config")).items()}
    ck = _d(t1.get("config_k_v"))
    warns = _strs(t1.get("warnings"))
    for mc, v in _d(t1.get("per_mass_config")).items():
        warns += [f"mass config {mc}: {w}" for w in _strs(_d(v).get("warnings")) if w not in warns]
    return FitFreeSummary(
        arrangement=_s(setup.get("arrangement")), pressure_pa=num(setup.get("mean_pressure_Pa")),
        files=list(dict.fromkeys(f for f in (_s(_d(r).get("file")) for r in _l(s.get("recordings"))) if f)),
        k_v_cyl=num(t1.get("k_v_cyl")), k_v_acc=num(t1.get("k_v_acc")),
        k_v_cyl_se=num(se.get("k_v_cyl")), k_v_acc_se=num(se.get("k_v_acc")),
        config_k_v=(num(ck.get("k_v_cyl")), num(ck.get("k_v_acc"))) if ck else None, per_mass_config=per,
        warnings=warns,
        calibration=_fit(s.get("calibration")), modes=_measured_modes(s.get("recordings")))


@dataclass
class ForcedRecording:
    file: str | None
    setup: str | None
    k_v: float | None
    epsilon: float | None
    epsilon_theory1: float | None


@dataclass
class FitForcedSummary:
    model: str | None = None
    k_v: float | None = None  # Theory 2, kg s^-1 m^-4
    k_v_ci95: tuple[float, float] | None = None
    epsilon: float | None = None  # Eq. 8, Theory 2
    epsilon_noise: float | None = None
    k_v_theory1: float | None = None
    epsilon_theory1: float | None = None
    joint: bool = False
    recordings: list[ForcedRecording] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    free_fit: Fit = field(default_factory=Fit)


def read_fit_forced(s: dict) -> FitForcedSummary:
    t2, t1, joint = _d(s.get("theory2")), _d(s.get("theory1")), _d(s.get("joint"))
    ci = [c for c in map(num, _l(t2.get("k_v_ci95"))) if c is not None]
    recs, warns = [], []
    for r in map(_d, _l(s.get("recordings"))):
        if r:
            recs.append(ForcedRecording(_s(r.get("file")), _s(r.get("setup")), num(r.get("k_v")),
                                        num(r.get("epsilon")), num(_d(r.get("theory1")).get("epsilon"))))
            warns += [w for w in _strs(r.get("warnings")) if w not in warns]
    warns += [w for w in _strs(joint.get("warnings")) if w not in warns]
    return FitForcedSummary(
        model=_s(s.get("model")), k_v=num(t2.get("k_v")), k_v_ci95=(ci[0], ci[1]) if len(ci) == 2 else None,
        epsilon=num(t2.get("epsilon")), epsilon_noise=num(t2.get("epsilon_noise")),
        k_v_theory1=num(t1.get("k_v")), epsilon_theory1=num(t1.get("epsilon")), joint=bool(joint),
        recordings=recs, warnings=warns, free_fit=_fit(s.get("free_fit")))


@dataclass
class Candidate:
    name: str
    step: Any
    params: dict[str, float | None]  # in the effect's own terms (specs/effects.md), e.g. stiffness N/m
    fit_params: dict[str, float | None]  # as fitted (e.g. a compliance)
    stderr: dict[str, float | None]  # of fit_params
    epsilon: float | None
    delta_aicc: float | None
    lm_score: float | None
    lrt: float | None
    p_value: float | None
    chi2_test: float | None
    at_bound: bool
    accepted: bool | None
    reasons: list[str]


@dataclass
class Remainder:
    setup: str | None
    channel: str | None
    band: str | None
    reduced_chi2: float | None


@dataclass
class DiagnoseSummary:
    outcome: str | None = None
    named: list[str] = field(default_factory=list)
    effects: dict[str, dict[str, float | str | None]] = field(default_factory=dict)
    k_v: float | None = None
    candidates: list[Candidate] = field(default_factory=list)
    epsilon_before: float | None = None
    epsilon_after: float | None = None
    epsilon_noise: float | None = None
    red_chi2_before: float | None = None  # reduced χ² on the scored data
    red_chi2_after: float | None = None
    ambiguous: list[str] = field(default_factory=list)
    remainder: list[Remainder] = field(default_factory=list)
    remainder_text: str | None = None  # where the gap sits, in words
    recommendation: str | None = None
    hold_out: str | None = None
    splits: list[tuple[str | None, str | None]] = field(default_factory=list)  # (setup, fit/test)
    config_out: str | None = None
    warnings: list[str] = field(default_factory=list)

    @property
    def held_out(self) -> bool:
        """Whether any data were held out from the fit (else scores are on the fitted data)."""
        return any(sp == "test" for _, sp in self.splits) if self.splits else True


def _candidate(c: dict) -> Candidate:
    acc = c.get("accepted")
    return Candidate(str(c.get("name", "?")), c.get("step"), _nums(c.get("params")),
                     _nums(c.get("fit_params")), _nums(c.get("stderr")), num(c.get("epsilon")),
                     num(c.get("delta_aicc")), num(c.get("lm_score")), num(c.get("lrt")),
                     num(c.get("p_value")), num(c.get("chi2_test")), c.get("at_bound") is True,
                     acc if isinstance(acc, bool) else None, _strs(c.get("reasons")))


def _band(x: Any) -> str | None:
    """A frequency band as written: "3-8 Hz", or [3, 8] (Hz)."""
    lims = [num(v) for v in _l(x)]
    if len(lims) == 2 and None not in lims:
        return f"{lims[0]:g}–{lims[1]:g} Hz"
    return _s(x) or (None if x is None else str(x))


def read_diagnose(s: dict) -> DiagnoseSummary:
    return DiagnoseSummary(
        outcome=_s(s.get("outcome")), named=_strs(s.get("named_effects")),
        effects={str(k): {str(p): (x if isinstance(x, str) else num(x)) for p, x in _d(v).items()}
                 for k, v in _d(s.get("effects")).items()}, k_v=num(s.get("k_v")),
        candidates=[_candidate(c) for c in map(_d, _l(s.get("candidates"))) if c],
        epsilon_before=num(s.get("epsilon_before")), epsilon_after=num(s.get("epsilon_after")),
        epsilon_noise=num(s.get("epsilon_noise")), red_chi2_before=num(s.get("reduced_chi2_test_before")),
        red_chi2_after=num(s.get("reduced_chi2_test_after")), ambiguous=_strs(s.get("ambiguous")),
        remainder=[Remainder(_s(r.get("setup")), _s(r.get("channel")), _band(r.get("band")),
                             num(r.get("reduced_chi2"))) for r in map(_d, _l(s.get("remainder"))) if r],
        remainder_text=_s(s.get("remainder_text")),
        recommendation=_s(s.get("recommendation")), hold_out=_s(s.get("hold_out")),
        splits=[(_s(x.get("setup")), _s(x.get("split"))) for x in map(_d, _l(s.get("splits"))) if x],
        config_out=_s(s.get("config_out")), warnings=_strs(s.get("warnings")))


@dataclass
class Provenance:
    software: str | None = None
    version: str | None = None
    environment: list[str] = field(default_factory=list)
    created: str | None = None
    command_line: list[str] | str | None = None
    config_file: str | None = None
    config_sha256: str | None = None
    resolved_sha256: str | None = None
    inputs: list[tuple[str, str]] = field(default_factory=list)  # (file, sha256)


def read_provenance(s: dict) -> Provenance:
    p, cfg = _d(s.get("provenance")), _d(_d(s.get("provenance")).get("config"))
    argv = p.get("command_line")
    return Provenance(
        software=str(p.get("software", "hiscli")) if p.get("version") is not None else None,
        version=None if p.get("version") is None else str(p["version"]),
        environment=[f"{k} {p[k]}" for k in ("python", "numpy", "scipy") if p.get(k) is not None],
        created=None if p.get("created") is None else str(p["created"]),
        command_line=[str(a) for a in argv] if isinstance(argv, list)
        else (None if argv is None else str(argv)),
        config_file=None if not cfg else str(cfg.get("file")), config_sha256=_s(cfg.get("sha256")),
        resolved_sha256=_s(cfg.get("resolved_sha256")),
        inputs=[(str(i.get("file")), str(i.get("sha256"))) for i in map(_d, _l(p.get("inputs"))) if i])


def command_of(s: dict) -> str:
    c = s.get("command")
    return c if isinstance(c, str) and c else "?"


def scalars(s: dict) -> list[tuple[str, Any]]:
    """The top-level scalars of a summary of a command the report does not know."""
    return [(k, v) for k, v in s.items()
            if k not in ("command", "provenance") and (v is None or isinstance(v, str | int | float | bool))]


READERS = {"predict": read_predict, "fit-free": read_fit_free, "fit-forced": read_fit_forced,
           "diagnose": read_diagnose}
