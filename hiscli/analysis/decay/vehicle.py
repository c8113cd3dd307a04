r"""Free decays of a vehicle on a post rig: its body modes from the body channels of multi-station pushes.

Each event is one push at one station (`impulse_station`).  The body is rigid, so the body channel at
station i (x_i forward, y_i left of the c.g.) is

    a_i = z̈ + y_i φ̈ − x_i θ̈ = P_i q̈,      q̈ = P⁺ a   (least squares over the stations; P⁺ = `body_map`),

with q = (z, φ, θ) (no θ for a roll-plane vehicle).  The event is fitted as the half-car's
(`hiscli.analysis.decay`, steps 1–7): one set of damped poles shared by every body channel, each channel
weighted by its own noise, and the residues mapped to the modal coordinates by P⁺: the joint fit of the
modal coordinates with their noise correlation respected.  The pencils seed each coordinate separately.
A full car's modes are coupled (bounce with pitch through the c.g. position, roll with pitch through an
HIS), so a coordinate holds several poles and the fit keeps as many as are significant.

The recording's modes come from all its events at once (`joint_fit`): one set of poles for every event,
each event with its own residues, every body mode kept.  One push excites each mode by how far the
pushed station is from the mode's node: on fullcar-roll-his (c.g. 1.13 m behind the front axle) a front
push moves bounce 8× more than pitch and a rear push the other way round, so an event alone keeps only
its strong mode of that close pair (14 % apart in ω_n, ζ 0.37 and 0.43) and the weak one it leaves out
pulls the strong one towards it (0.4 %, 3 standard errors, on the post rig's decays).  The events' own
fits seed the joint fit and name its poles, and give the per-event table.  The joint fit's standard
errors are at least the jackknife's over the events; where one body ω_n is not determined to
`JOINT_MAX_SE` the joint fit is no result and the events' inverse-variance means stand in (a warning
says so: their errors leave out that bias).  Each event's residues are free for every pole in every
coordinate, so in a front push the weak pitch pole can take part of bounce's decay: at the rig's default
campaign (`hiscli.rig.post.experiments.vehicle_pushes`, 12 pushes, 0.02 m/s² noise) the joint fit's bounce
and pitch errors are 1–3 % and its ω_n 1–4 % off (seeds 1–8), where the events' means' are 0.1–0.2 % and
within 0.3 %; `hiscli.fitting.vehicle_free.measured_modes` then takes the means.

Naming (`name_by_shapes`).  A pole's residue vector over q, R_k, is its mode shape (up to a complex
factor, whatever the push), so poles are matched to the model's modes (`hiscli.model.vehicle_modes`,
every mode, body and wheel hop, with its shape over q) by the mass-weighted modal assurance criterion

    MAC_jk = |v_jᴴ W R_k|² / ((v_jᴴ W v_j)(R_kᴴ W R_k)),   W = diag(m, I_xx, I_yy),

one-to-one (`linear_sum_assignment`) at the cost −ln MAC_jk + |ln(ω_k/ω_j)|: the shape decides, the
frequency only breaks ties between modes of one shape (a wheel hop's body part can look like bounce).  A
match counts only with MAC ≥ `MIN_MAC` and ω_k within a factor `MAX_FREQUENCY_RATIO` of the model's, and
for poles damped less than the nuisance limit.  Reported: bounce, roll and pitch.

Warp is not reported from the body channels.  The body is rigid, so they hold no warp coordinate (with
four stations the fourth combination of the body channels is noise); the model's warp mode is an
articulation of the wheels at wheel-hop frequency, whose body part is pure roll like that of wheel hop
in roll (same shape, 3 % apart in frequency on the example cars, both outside the body-mode range of the
gates): no rule on the body channels can tell the two apart, so warp would be named by frequency alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from hiscli.analysis.decay.analyse import FittedPoles, fit_prepared, summarise
from hiscli.analysis.decay.impulse import checked_columns
from hiscli.analysis.decay.params import DEFAULT_PARAMS, N_LIN, DecayFitParams, blas_single_thread
from hiscli.analysis.decay.pencil import _near
from hiscli.analysis.decay.results import DecayFit, FreeDecayResult, UnusableEvent
from hiscli.analysis.decay.varpro import _fit_pruned, _modal_params, _nls
from hiscli.analysis.decay.window import _Event, prepare_event
from hiscli.errors import InputError

COORDINATES = ("bounce", "roll", "pitch")  # q = (z, φ, θ): m/s², rad/s², rad/s²
VEHICLE_MODES = COORDINATES  # the modes named: the body's (warp: module docstring)
MIN_MAC = 0.5  # a pole matches a model mode only if their shapes agree this well ...
MAX_FREQUENCY_RATIO = 2.0  # ... and their natural frequencies within this factor
# a body mode of the joint fit with a larger relative standard error of ω_n makes it no result: the
# events' means then stand in, whose bias (a mode too weak in a push left out) was ≤ 0.5 % on the post rig's
# decays, so a joint error above 2 % carries less (at the rig's default noise, one push per station: 3–10 %)
JOINT_MAX_SE = 0.02


@dataclass(frozen=True)
class ReferenceMode:
    """A model mode to name fitted poles by: its name, pole s (rad/s) and shape over the body coordinates."""

    name: str
    s: complex
    shape: np.ndarray  # complex (n_body,)

    @property
    def omega_n(self) -> float:
        return abs(self.s)


@dataclass(frozen=True)
class VehicleLayout:
    """What the fit needs of the vehicle: station names and positions from the c.g. (m), the body's mass
    and inertias (the MAC's weights, n_body of them) and the model's modes to name poles by."""

    stations: tuple[str, ...]
    x: np.ndarray
    y: np.ndarray
    body_inertia: np.ndarray  # (m, I_xx[, I_yy])
    reference: tuple[ReferenceMode, ...]

    @property
    def n_body(self) -> int:
        return len(self.body_inertia)

    @property
    def coordinates(self) -> tuple[str, ...]:
        return COORDINATES[:self.n_body]


def body_map(layout: VehicleLayout) -> np.ndarray:
    """P⁺ (n_body, n_station): the least-squares modal coordinates q̈ = P⁺ a of the body channels a, P the
    rigid body's (`hiscli.analysis.body.rigid_body_matrix`; module docstring)."""
    from hiscli.analysis.body import rigid_body_matrix

    positions = {s: (float(x), float(y)) for s, x, y in zip(layout.stations, layout.x, layout.y, strict=True)}
    P = rigid_body_matrix(layout.stations, positions, layout.n_body == 3)
    if np.linalg.matrix_rank(P) < layout.n_body:
        raise InputError("stations", f"their positions do not determine the body's {layout.n_body} "
                                     "coordinates")
    return np.linalg.pinv(P)


def mac(reference: np.ndarray, fitted: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """MAC_jk (n_ref, n_fit) of reference shapes (n_ref, n) and fitted shapes (n, n_fit), W = diag(weights)
    (module docstring)."""
    cross = np.abs(np.conj(reference) @ (weights[:, None] * fitted)) ** 2
    na = np.real(np.sum(np.abs(reference) ** 2 * weights, axis=1))
    nb = np.real(np.sum(np.abs(fitted) ** 2 * weights[:, None], axis=0))
    return cross / np.maximum(np.outer(na, nb), 1e-300)


def name_by_shapes(fp: FittedPoles, layout: VehicleLayout) -> dict[str, tuple[int, int]]:
    """Mode name -> (output channel of its largest weighted coordinate, pole), by the rule of the module
    docstring, for the names of `VEHICLE_MODES`."""
    nb = layout.n_body
    cand = np.nonzero(fp.zeta < fp.params.nuisance_zeta)[0]
    if not len(cand) or not layout.reference:
        return {}
    shapes = fp.R[:nb, cand]
    M = mac(np.array([r.shape for r in layout.reference]), shapes, layout.body_inertia)
    w_ref = np.array([r.omega_n for r in layout.reference])
    ratio = np.abs(np.log(fp.omega_n[cand][None, :] / w_ref[:, None]))
    cost = -np.log(np.maximum(M, 1e-12)) + ratio
    out = {}
    for j, i in zip(*linear_sum_assignment(cost), strict=True):
        ref, k = layout.reference[j], int(cand[i])
        if ref.name in VEHICLE_MODES and M[j, i] >= MIN_MAC and ratio[j, i] <= np.log(MAX_FREQUENCY_RATIO):
            c = int(np.argmax(layout.body_inertia * np.abs(fp.R[:nb, k]) ** 2))
            out[ref.name] = (c, k)
    return out


def fit_vehicle_event(data: np.ndarray, fs: float, channels: list[str], layout: VehicleLayout, *,
                      hint_s: float | None = None, impulse_station: str = "", name: str = "", where: str = "",
                      params: DecayFitParams = DEFAULT_PARAMS) -> DecayFit:
    """The body modes of one push (acceleration (n, n_channels) with `body_<station>` for every station):
    the fitted outputs are the modal coordinates (`layout.coordinates`)."""
    return _fit_one(data, fs, channels, layout, hint_s, impulse_station, name, where, params)[0]


def _fit_one(data, fs, channels, layout, hint_s, impulse_station, name, where, params):
    """(`DecayFit`, the prepared event) of one push."""
    data = np.asarray(data, dtype=float)
    if data.ndim != 2 or data.shape[1] != len(channels):
        raise InputError(where, f"acceleration has shape {data.shape}, expected (n, {len(channels)})")
    body = [f"body_{s}" for s in layout.stations]
    missing = [c for c in body if c not in channels]
    if missing:
        raise InputError(where, f"missing channel {missing[0]} (a vehicle's free decay needs body_<station> "
                                f"for every station: {', '.join(body)})")
    y = checked_columns(data, channels, body, where)
    wheels = [f"wheel_{s}" for s in layout.stations if f"wheel_{s}" in channels]
    aux = np.column_stack([data[:, channels.index(c)] for c in wheels]) if wheels else None
    ev = prepare_event(y, fs, body_map(layout), layout.coordinates, layout.n_body, hint_s, where, params,
                       n_push=len(body), aux=aux)
    fit = fit_prepared(ev, lambda fp: name_by_shapes(fp, layout), impulse_side=impulse_station, name=name,
                       where=where)
    return fit, ev


@dataclass
class JointModes:
    """The body modes of a recording from all its events at once (`joint_fit`): `modes[name]` holds
    omega_n, zeta, omega_n_se, zeta_se; every fitted pole with its name ("mode<k>" if none) and its shape
    over the body coordinates; the common window length (samples) and the events fitted; `problem`, why
    the fit is no result (a body mode undetermined)."""

    modes: dict[str, dict[str, float]]
    poles: np.ndarray
    pole_names: list[str]
    shapes: np.ndarray
    n_samples: int
    events: list[str]
    problem: str | None = None  # why its modes cannot be used (then the events' means stand in), or None


@dataclass
class VehicleDecayResult(FreeDecayResult):
    """`FreeDecayResult` (each event fitted alone) and the joint fit of all events."""

    joint: JointModes | None = None


def _seeds(fits: list[DecayFit], layout: VehicleLayout) -> tuple[list[str], list[complex], list[complex]]:
    """(body mode names, their seeds, other candidates) for the joint fit: per body mode the median pole of
    the events that named it (the model's pole where none did); the events' other poles, one per cluster."""
    names, body = [], []
    for r in layout.reference:
        if r.name in layout.coordinates:
            got = [f.poles[f.pole_names.index(r.name)] for f in fits if r.name in f.pole_names]
            names.append(r.name)
            body.append(complex(np.median(np.real(got)), np.median(np.imag(got))) if got else r.s)
    other: list[complex] = []
    for f in fits:
        for z, nm in zip(f.poles, f.pole_names, strict=True):
            if nm not in layout.coordinates and all(not _near(z, o) for o in other + body):
                other.append(complex(z))
    return names, body, other


def joint_fit(pairs: list[tuple[DecayFit, _Event]], layout: VehicleLayout) -> JointModes:
    """One set of poles for every event: each event's free-decay window (from its own start, cut to the
    shortest) in noise units side by side, each column with its own residues, offset and drift, fitted by
    the same variable projection (`_nls`).  Every body mode is kept (seeded by `_seeds`, named by its seed):
    a mode strong in one push (bounce in a front one) and weak in another is then determined by all of
    them, and its weak appearances no longer go unmodelled and bias their strong neighbour (by up to
    √(its gain) standard errors; 0.4 % on pitch, 3 σ, in tests).  Where the data cannot separate two modes
    their standard errors say so.  The other poles (wheel hop, transients) are those the pruned fit keeps
    (`_fit_pruned`) more than 10 % in ω_n from every body seed.  Each pole's shape: the first right
    singular vector of its residues over the events (mass-weighted)."""
    fits = [f for f, _ in pairs]
    n = min(f.window[1] - f.window[0] for f in fits)
    ev0 = pairs[0][1]
    Y = np.hstack([ev.yw[f.window[0]:f.window[0] + n] for f, ev in pairs])
    names, body, other = _seeds(fits, layout)
    sel = _fit_pruned(Y, ev0.fs, body, other, excess=ev0.params.noise_excess)
    lw = np.log(np.abs(body))
    extra = [z for z in (sel.poles if sel is not None else []) if np.min(np.abs(np.log(abs(z)) - lw)) > 0.1]
    fit = _nls(Y, ev0.fs, np.array(body + extra))
    wn, zeta, wn_se, z_se = _modal_params(fit)
    p, nb, C = len(fit.poles), layout.n_body, ev0.y.shape[1]
    R = []
    for e, (_, ev) in enumerate(pairs):
        c = fit.coef[:, e * C:(e + 1) * C] * ev.sig
        R.append((ev.Tm @ (c[N_LIN:N_LIN + p] - 1j * c[N_LIN + p:]).T)[:nb])  # (nb, p)
    sw = np.sqrt(layout.body_inertia)
    shapes = np.column_stack([np.linalg.svd(np.array([r[:, k] for r in R]) * sw)[2][0] / sw
                              for k in range(p)])
    modes = {nm: {"omega_n": float(wn[k]), "zeta": float(zeta[k]), "omega_n_se": float(wn_se[k]),
                  "zeta_se": float(z_se[k])} for k, nm in enumerate(names)}
    pole_names = names + [f"mode{k}" for k in range(len(names), p)]
    bad = [nm for k, nm in enumerate(names) if not (wn_se[k] < JOINT_MAX_SE * wn[k] and zeta[k] < 1.0
                                                   and abs(np.log(wn[k] / abs(body[k]))) < np.log(1.5))]
    problem = (f"the joint fit of the {len(fits)} events could not determine {', '.join(bad)} (a standard "
               f"error above {100 * JOINT_MAX_SE:g} % or a pole run off from its seed)") if bad else None
    return JointModes(modes, fit.poles, pole_names, shapes, int(n), [f.event for f in fits], problem)


def with_jackknife(joint: JointModes, pairs: list, layout: VehicleLayout) -> JointModes:
    """The joint fit's standard errors no smaller than the jackknife's over the events (E ≥ 3):
    se_J² = (E − 1)/E Σ_i (θ_(i) − θ̄)², θ_(i) the joint fit without event i.  The linearised errors of the
    variable projection are too small where two heavily damped modes lie close (bounce and pitch: 40 % too
    small from four pushes, in tests); the jackknife sees the spread the data give.  A body mode whose
    error is then above `JOINT_MAX_SE` makes the fit no result (`JointModes.problem`)."""
    E = len(pairs)
    if E < 3 or joint.problem is not None:
        return joint
    loo = [joint_fit(pairs[:i] + pairs[i + 1:], layout) for i in range(E)]
    for name, m in joint.modes.items():
        for q in ("omega_n", "zeta"):
            th = np.array([j.modes[name][q] for j in loo])
            m[f"{q}_se"] = max(m[f"{q}_se"], float(np.sqrt((E - 1) / E * np.sum((th - th.mean()) ** 2))))
    bad = [nm for nm, m in joint.modes.items() if not m["omega_n_se"] < JOINT_MAX_SE * m["omega_n"]]
    if bad:
        joint.problem = (f"the joint fit of the {E} events could not determine {', '.join(bad)} (its "
                         f"jackknife standard error over the events is above {100 * JOINT_MAX_SE:g} %)")
    return joint


def analyse_vehicle_decay(events, fs: float, channels: list[str], layout: VehicleLayout, where: str, *,
                          params: DecayFitParams = DEFAULT_PARAMS, skip_unusable: bool = False,
                          import_warnings=()) -> VehicleDecayResult:
    """Fit every event (each with `acceleration`, `name`, `impulse_time_s` and `impulse_station`) of a
    vehicle's free-decay recording alone (per mode the mean and spread over the events, `summarise`), then
    all of them jointly (`joint_fit`, its errors `with_jackknife`).  Errors and `skip_unusable` as
    `analyse_free_decay`'s."""
    if not events:
        raise InputError(where, "no events in /events")
    pairs, skipped = [], []
    with blas_single_thread():
        for i, ev in enumerate(events):
            nm = ev.name or f"{i:03d}"
            station = getattr(ev, "impulse_station", None) or getattr(ev, "impulse_side", "")
            try:
                pairs.append(_fit_one(ev.acceleration, fs, list(channels), layout, ev.impulse_time_s, station,
                                      nm, f"{where}:/events/{nm}", params))
            except UnusableEvent as exc:
                if not skip_unusable or (not pairs and i == len(events) - 1):
                    raise
                skipped.append(str(exc))
        joint = with_jackknife(joint_fit(pairs, layout), pairs, layout)
    res = summarise([f for f, _ in pairs], where, VEHICLE_MODES, skipped, import_warnings)
    return VehicleDecayResult(**vars(res), joint=joint)
