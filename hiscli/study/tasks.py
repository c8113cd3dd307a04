r"""What a study computes at each point.  Tasks take plain dicts and return plain numbers (no files).

`predict` (per point, a few milliseconds):
- the four modes, ω_n = |s| and ζ = −Re s/|s| of the roots of det B(s) = 0 (`fast_modes`): each mode of
  the base config (the same reference for every point, so a point's result depends on it alone) seeds
  the point's lumped model frozen at that mode's frequency; the eigenvalue of the same character (kinetic
  energy shares) starts a Newton iteration on ln det B batched over the four modes.  Where that fails,
  or the modes come out of another character, the full search of `hiscli.model.modes` runs.
  `fast_modes_many` does the same for many draws of one model (`hiscli.study.stack.ModelStack`, for
  `his predict --uncertainty`), each step one evaluation of B for every draw's roots;
- the peak of each transmissibility |T_c(f)| (right wheel, bounce, roll) on the study's frequency axis,
  refined by a parabola through the largest sample and its neighbours;
- the quasi-static bounce and roll stiffness of the body with the wheels held:
  K_qs = Re B(jε)[2:, 2:] as ε → 0 (suspension springs and the gas springs of the HIS).

`campaign` (per point, 5–10 s for the small default programme): virtual-rig recordings of the point,
then fit-free (Theory 1), fit-forced (Theory 2) and optionally diagnose, reduced to numbers.
"""

from __future__ import annotations

import copy
import traceback

import numpy as np
from pydantic import ValidationError

from hiscli.config.load import format_validation_error
from hiscli.config.schema import RigConfig
from hiscli.config.setup import OUTPUTS
from hiscli.errors import InputError
from hiscli.model import halfcar_from_config
from hiscli.model.modes import MODE_NAMES, ModalResult, halfcar_shares
from hiscli.units import hz_to_rad, parse_quantity

EPS_QS = 1e-6  # rad/s: the quasi-static limit of B(jε)
_GUESSES: dict[tuple, ModalResult | None] = {}  # per worker process: the base config's modes by setup


# --- configs of a point ------------------------------------------------------------------------
def set_path(data: dict, key: str, value) -> None:
    """data[a][b][c] = value for key "a.b.c" (integer-keyed mappings accept "4" for 4)."""
    keys = key.split(".")
    node = data
    for k in keys[:-1]:
        if not isinstance(node, dict):
            raise InputError(key, f"{k!r} is not inside a mapping")
        k = _key(node, k)
        node = node.setdefault(k, {})
    if not isinstance(node, dict):
        raise InputError(key, "parent is not a mapping")
    node[_key(node, keys[-1])] = value


def _key(node: dict, k: str):
    if k not in node and k.isdigit() and int(k) in node:
        return int(k)
    return k


def point_setup(base: dict, setup: dict, values: dict) -> tuple[RigConfig, int, str, float | None]:
    """The validated config and setup (mass config, arrangement, pressure in Pa or None) of a point."""
    data = copy.deepcopy(base)
    setup = dict(setup)
    for k, v in values.items():
        if k.startswith("setup."):
            setup[k[len("setup."):]] = v
        else:
            set_path(data, k, v)
    try:
        cfg = RigConfig.model_validate(data)
    except ValidationError as err:
        raise format_validation_error(err, "point") from None
    mc = setup.get("mass_config")
    mc = int(mc) if mc is not None else min(cfg.mass_configs)
    if mc not in cfg.mass_configs:
        raise InputError("setup.mass_config", f"{mc} is not a mass config of this rig")
    arr = setup.get("arrangement") or cfg.hydraulics.arrangement
    p = setup.get("pressure")
    p = parse_quantity(p, "pressure") if p is not None else None
    return cfg, mc, arr, p


# --- predict -----------------------------------------------------------------------------------
def _guesses(base: dict, base_id: str, setup: dict, mc: int, arr: str) -> ModalResult | None:
    key = (base_id, mc, arr, str(setup.get("pressure")))
    if key not in _GUESSES:
        try:
            cfg, _, _, p = point_setup(base, {**setup, "mass_config": mc, "arrangement": arr}, {})
            _GUESSES[key] = halfcar_from_config(cfg, mc, arr, p).modes()
        except InputError:
            _GUESSES[key] = None
    return _GUESSES[key]


class _One:
    """One model as a stack of one draw (the interface of `hiscli.study.stack.ModelStack`)."""

    size = 1

    def __init__(self, model):
        self.model, self.M, self.label = model, model.mech.M, model.label

    def dynamic_stiffness(self, s: np.ndarray, owner: np.ndarray) -> np.ndarray:
        return self.model.dynamic_stiffness(s)


def _frozen(M: np.ndarray, B0: np.ndarray, omega0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues (n, 8) and the displacement parts of the eigenvectors (n, 4, 8) of the lumped model
    with the hydraulics frozen at each ω0 (B0 = B(jω0), M one mass matrix or one per ω0):
    K_eq = Re B(jω0) + ω0² M, C_eq = Im B(jω0)/ω0."""
    K_eq = B0.real + omega0[:, None, None] ** 2 * M
    C_eq = B0.imag / omega0[:, None, None]
    Minv = np.linalg.inv(M)
    n = omega0.size
    A = np.zeros((n, 8, 8))
    A[:, :4, 4:] = np.eye(4)
    A[:, 4:, :4] = -Minv @ K_eq
    A[:, 4:, 4:] = -Minv @ C_eq
    lam, vec = np.linalg.eig(A)
    return lam, vec[:, :4, :]


def _newton_batch(stack, s: np.ndarray, owner: np.ndarray, tol: float = 1e-9,
                  maxit: int = 60) -> tuple[np.ndarray, np.ndarray]:
    """Newton on ln det B for many roots at once (root j of draw owner[j] of `stack`):
    s ← s − 1/tr(B⁻¹ B'), B' by central differences, steps limited to 0.3 |s| (as `hiscli.model.modes`).
    Returns the roots and whether each converged (a singular B fails every unfinished root)."""
    s = np.array(s, dtype=complex)
    ok = np.zeros(s.size, bool)
    active = np.arange(s.size)
    for _ in range(maxit):
        k = active.size
        sa, o = s[active], owner[active]
        h = 1e-6 * np.abs(sa)
        B = stack.dynamic_stiffness(np.concatenate([sa, sa + h, sa - h]), np.concatenate([o, o, o]))
        dB = (B[k:2 * k] - B[2 * k:]) / (2 * h)[:, None, None]
        try:
            g = np.trace(np.linalg.solve(B[:k], dB), axis1=1, axis2=2)
        except np.linalg.LinAlgError:
            return s, ok
        zero = g == 0  # that root fails
        step = 1.0 / np.where(zero, 1.0, g)
        big = np.abs(step) > 0.3 * np.abs(sa)
        step[big] *= 0.3 * np.abs(sa[big]) / np.abs(step[big])
        s[active] = np.where(zero, sa, sa - step)
        done = ~zero & ~(np.abs(step) >= tol * np.abs(s[active]))
        ok[active[done]] = True
        active = active[~zero & ~done]
        if active.size == 0:
            break
    return s, ok


def fast_modes(model, ref: ModalResult, seed_iterations: int = 1) -> ModalResult | None:
    """The modes of `model` seeded from the reference modes `ref` (see the module docstring), or None."""
    return fast_modes_many(_One(model), ref, seed_iterations)[0]


def fast_modes_many(stack, ref: ModalResult, seed_iterations: int = 1) -> list[ModalResult | None]:
    """`fast_modes` of every draw of `stack` (a `hiscli.study.stack.ModelStack`, or `_One` model) at once:
    each step evaluates B(s) for all draws' roots in one call; each draw's roots follow the iterations
    they would follow alone.  None for a draw whose roots fail (see the module docstring)."""
    names = [m.name for m in ref.modes]
    d, k = stack.size, len(names)
    owner = np.repeat(np.arange(d), k)  # root j (mode j % k) belongs to draw owner[j]
    col = np.tile([MODE_NAMES.index(n) for n in names], d)
    M = stack.M if stack.M.ndim == 2 else stack.M[owner]
    m = np.diagonal(M, axis1=-2, axis2=-1)
    w = np.tile([mode.omega_n for mode in ref.modes], d)
    seeds = np.empty(d * k, complex)
    live = np.arange(d * k)  # the roots of the draws whose seeds still iterate
    for _ in range(seed_iterations):  # the fixed point ω0 ← |λ| of each mode's frozen model (one step
        # suffices: more steps do not cut the fallbacks on the README's map, k_v or mass designs)
        wl, ml = w[live], (m if m.ndim == 1 else m[live][:, None, :])
        lam, vec = _frozen(M if M.ndim == 2 else M[live], stack.dynamic_stiffness(1j * wl, owner[live]), wl)
        sh = halfcar_shares(ml, np.swapaxes(vec, 1, 2))  # (n, 8, 4)
        sh = np.where((lam.imag > 1e-9)[..., None], sh, -1.0)
        pick = np.argmax(sh[np.arange(live.size), :, col[live]], axis=1)
        seeds[live] = lam[np.arange(live.size), pick]
        w_new = np.abs(seeds[live])
        settled = np.ones(d, bool)  # a draw's seeds settle when all its modes do
        np.logical_and.at(settled, owner[live], np.abs(w_new - wl) < 1e-6 * wl)
        w[live] = w_new
        live = live[~settled[owner[live]]]
        if live.size == 0:
            break
    s, ok = _newton_batch(stack, seeds, owner)
    roots = s.reshape(d, k)
    good = ok.reshape(d, k).all(axis=1) & ~np.any(roots.imag <= 0, axis=1)
    gaps = np.abs(roots[:, :, None] - roots[:, None, :]) + np.eye(k) * 1e300
    good &= ~(gaps.min(axis=(1, 2)) <= 1e-6 * np.abs(roots).min(axis=1))  # two seeds found the same root
    out: list[ModalResult | None] = [None] * d
    idx = np.flatnonzero(good)
    if idx.size == 0:
        return out
    rows = (idx[:, None] * k + np.arange(k)).ravel()
    B = stack.dynamic_stiffness(s[rows], owner[rows])
    res, shapes, shares = _null_vectors(B, np.broadcast_to(m, (d * k, 4))[rows])
    res, shares_list = res.tolist(), shares.tolist()
    for j, i in enumerate(idx):
        at = slice(j * k, (j + 1) * k)
        result = _named(roots[i], res[at], shapes[at], shares[at], shares_list[at], stack.label)
        if sorted(mode.name for mode in result.modes) == sorted(names):
            out[i] = result
    return out


def _null_vectors(B: np.ndarray, m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Residuals (smallest singular value of B at each root relative to its largest), mode shapes (null
    vectors of B, largest component 1) and their kinetic-energy shares (masses m, (…, 4))."""
    _, sv, vh = np.linalg.svd(B)
    v = vh[:, -1, :].conj()
    shapes = v / v[np.arange(v.shape[0]), np.argmax(np.abs(v), axis=1)][:, None]
    return sv[:, -1] / sv[:, 0], shapes, halfcar_shares(m, v)


def _named(roots: np.ndarray, res: list, shapes: np.ndarray, shares: np.ndarray, shares_list: list,
           label: dict) -> ModalResult:
    """The modes at `roots` with names assigned one-to-one (linear_sum_assignment on −ln share)."""
    from scipy.optimize import linear_sum_assignment

    from hiscli.model.modes import Mode

    rows, cols = linear_sum_assignment(-np.log(shares + 1e-300))
    modes = []
    for r, c in zip(rows, cols, strict=True):
        modes.append(Mode(name=MODE_NAMES[c], s=complex(roots[r]), shape=shapes[r], residual=res[r],
                          iterations=0, energy_shares=dict(zip(MODE_NAMES, shares_list[r], strict=True))))
    modes.sort(key=lambda m: MODE_NAMES.index(m.name))
    return ModalResult(modes=modes, label=dict(label))


def refine_peak(f: np.ndarray, mag: np.ndarray) -> tuple[float, float]:
    """Peak (frequency, magnitude) of sampled |T|: a parabola through the largest sample and its two
    neighbours (vertex f* = f_i + h/2 (m₋ − m₊)/(m₋ − 2m_i + m₊) on a uniform axis)."""
    i = int(np.argmax(mag))
    if i == 0 or i == mag.size - 1:
        return float(f[i]), float(mag[i])
    m0, m1, m2 = mag[i - 1], mag[i], mag[i + 1]
    den = m0 - 2 * m1 + m2
    if den >= 0:
        return float(f[i]), float(m1)
    x = 0.5 * (m0 - m2) / den  # in steps, within (-1/2, 1/2)
    h = f[i + 1] - f[i]
    return float(f[i] + x * h), float(m1 - 0.25 * (m0 - m2) * x)


def quasi_static_stiffness(model) -> tuple[float, float]:
    """Bounce (N/m) and roll (N m/rad) stiffness of the body with the wheels held, at ω → 0."""
    B = model.dynamic_stiffness(np.array([1j * EPS_QS]))[0]
    return float(B[2, 2].real), float(B[3, 3].real)


def predict_point(base: dict, base_id: str, setup: dict, task: dict, point: dict) -> dict:
    cfg, mc, arr, p = point_setup(base, setup, point["values"])
    model = halfcar_from_config(cfg, mc, arr, p, pressure_source="setup.pressure")
    from hiscli.model.modes import solve_modes

    ref = _guesses(base, base_id, setup, mc, arr)
    modes = (fast_modes(model, ref) if ref is not None else None) or solve_modes(model)
    out: dict = {}
    names = {m.name: m for m in modes.modes}
    missing = {"bounce", "roll"} - set(names)
    if missing:
        raise InputError("point", f"the model has no {' or '.join(sorted(missing))} mode")
    for name in MODE_NAMES:
        m = names.get(name)
        out[f"{name}_omega_n_rad_s"] = m.omega_n if m else float("nan")
        out[f"{name}_frequency_Hz"] = m.frequency_hz if m else float("nan")
        out[f"{name}_zeta"] = m.zeta if m else float("nan")
    f = np.linspace(0.0, task["fmax_Hz"], task["frequencies"] + 1)[1:]
    mags = model.transmissibility(hz_to_rad(f)).magnitudes()
    for j, ch in enumerate(OUTPUTS):
        fp, mp = refine_peak(f, mags[:, j])
        out[f"{ch}_peak"], out[f"{ch}_peak_Hz"] = mp, fp
    out["k_bounce_qs_N_m"], out["k_roll_qs_N_m_rad"] = quasi_static_stiffness(model)
    return out


# --- chunks --------------------------------------------------------------------------------------
def run_chunk(kind: str, base: dict, base_id: str, setup: dict, task: dict, points: list[dict]) -> list:
    """Evaluate a chunk of points; a failing point returns its error and the chunk goes on.

    Returns [(index, key, {"outputs": {...}} or {"error": "..."}), ...].  BLAS runs on one thread."""
    from threadpoolctl import threadpool_limits

    fn = {"predict": predict_point, "campaign": campaign_point}[kind]
    out = []
    with threadpool_limits(1):
        for pt in points:
            try:
                res = {"outputs": fn(base, base_id, setup, task, pt)}
            except InputError as exc:
                res = {"error": f"{exc.where}: {exc.what}"}
            except Exception as exc:  # a numerical failure at one point: recorded, the study goes on
                tb = traceback.extract_tb(exc.__traceback__)[-1]
                res = {"error": f"{type(exc).__name__}: {exc} ({tb.filename.split('/')[-1]}:{tb.lineno})"}
            out.append((pt["index"], pt["key"], res))
    return out


# --- campaign ------------------------------------------------------------------------------------
def campaign_point(base: dict, base_id: str, setup: dict, task: dict, point: dict) -> dict:
    """Virtual-rig decays and sweeps of the point, then Theory 1, Theory 2 and (optionally) diagnose."""
    from hiscli.study.campaign import run_campaign

    cfg, mc, arr, p = point_setup(base, setup, point["values"])
    explicit = setup.get("mass_config") is not None or "setup.mass_config" in point["values"]
    return run_campaign(cfg, task, np.random.SeedSequence(point["seed"]), mc if explicit else None, p)
