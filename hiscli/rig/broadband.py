r"""The broadband experiment on the virtual rig (`simulate_broadband`).

Broadband (format version 2): the left wheel follows one long prescribed displacement per run, tapered in
and out by the quintic ramp (so y, ẏ, ÿ start and end at 0):
- random: band-limited Gaussian noise by FFT synthesis, a flat displacement spectrum on [f_lo, f_hi] with
  complex-normal coefficients from the seed, scaled to the RMS `amplitude` before the taper; its exact
  derivatives come from the same spectrum (jω, −ω²);
- chirp: y = X sin φ(t), a log (or linear) sweep φ̇ = 2π f(t) from f_lo/1.2 to 1.1 f_hi, X the peak.
The drive is tabulated on the half-step grid of RK4 (all stage times fall on it).  Several runs go as one
batch; each has its own drive (random) and noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hiscli.config.schema import RigConfig
from hiscli.errors import InputError
from hiscli.io.types import Recording, Run
from hiscli.rig.channels import (
    EXTRA_NOISE,
    _channels,
    _check_finite,
    _noise_std,
    _observer,
    _ramp,
    _recorded,
    _root,
    _truth,
    check_extra_channels,
)
from hiscli.rig.equations import RigOptions, build_system, resolve_setup
from hiscli.rig.settings import BroadbandDrive, RigRun, settings_from
from hiscli.rig.stepping import StepPlan, plan_steps

CHIRP_EXTEND = (1.2, 1.1)  # the sweep runs from f_lo/1.2 to 1.1·f_hi, so the band's edges get full drive
BROADBAND_FS = 200.0  # Hz, the broadband experiment's default sampling rate


def _taper(t: np.ndarray, duration: float, t_in: float, t_out: float) -> np.ndarray:
    """w, ẇ, ẅ (3, n) of the taper r(t/t_in)·r((T − t)/t_out): 0 at both ends with two derivatives."""
    a, ad, add = _ramp(t / t_in)
    b, bd, bdd = _ramp((duration - t) / t_out)
    ad, add, bd, bdd = ad / t_in, add / t_in**2, -bd / t_out, bdd / t_out**2
    return np.stack([a * b, ad * b + a * bd, add * b + 2.0 * ad * bd + a * bdd])


def _apply_taper(y: np.ndarray, w: np.ndarray) -> np.ndarray:
    """[y, ẏ, ÿ] (3, n) of w·y0 from y0's (3, n) and the taper's (3, n)."""
    return np.stack([w[0] * y[0], w[0] * y[1] + w[1] * y[0], w[0] * y[2] + 2.0 * w[1] * y[1] + w[2] * y[0]])


def random_drive(t: np.ndarray, band_hz: tuple[float, float], rms: float,
                 rng: np.random.Generator) -> np.ndarray:
    """Band-limited Gaussian displacement [y, ẏ, ÿ] (3, n) on the uniform grid `t` (before the taper).

    FFT synthesis: coefficients Y_k ~ CN(0, 1) for f_k in [f_lo, f_hi] (f_k = k/(n h)), 0 elsewhere;
    y = irfft(Y), ẏ = irfft(jω Y), ÿ = irfft(−ω² Y), scaled so that RMS(y) = `rms`."""
    n, h = t.size, float(t[1] - t[0])
    f = np.fft.rfftfreq(n, h)
    band = (f >= band_hz[0]) & (f <= band_hz[1])
    Y = np.zeros(f.size, complex)
    Y[band] = rng.standard_normal(band.sum()) + 1j * rng.standard_normal(band.sum())
    w = 2.0 * np.pi * f
    y = np.stack([np.fft.irfft(Y, n), np.fft.irfft(1j * w * Y, n), np.fft.irfft(-(w**2) * Y, n)])
    return y * (rms / np.sqrt(np.mean(y[0] ** 2)))


def chirp_drive(t: np.ndarray, f0: float, f1: float, duration: float, peak: float,
                sweep: str = "log") -> np.ndarray:
    """Swept sine y = X sin φ(t) [y, ẏ, ÿ] (3, n), φ̇ = 2π f(t) from f0 to f1 over `duration`:
    log f = f0 r^(t/T), r = f1/f0, φ = 2π f0 T (r^(t/T) − 1)/ln r; linear f = f0 + (f1 − f0) t/T."""
    T = duration
    if sweep == "log":
        lr = math.log(f1 / f0)
        fr = f0 * np.exp(lr * t / T)
        phi, fdot = 2.0 * np.pi * f0 * T * (np.exp(lr * t / T) - 1.0) / lr, fr * lr / T
    else:
        fr = f0 + (f1 - f0) * t / T
        phi, fdot = 2.0 * np.pi * (f0 * t + 0.5 * (f1 - f0) * t**2 / T), np.full_like(t, (f1 - f0) / T)
    pd, pdd = 2.0 * np.pi * fr, 2.0 * np.pi * fdot
    s, c = np.sin(phi), np.cos(phi)
    return peak * np.stack([s, c * pd, -s * pd**2 + c * pdd])


@dataclass(frozen=True)
class DriveGrid:
    """A broadband batch's integration: its step plan, step `dt`, `n_steps`, and the drive table `table`
    (n_grid, runs, 3) on the half-step grid h = dt/2 (RK4 and ETDRK4 evaluate the drive at t, t + dt/2,
    t + dt: all on it), for the band (lo, hi, t_in, t_out) of `_broadband_band`; the half-car rig's and the
    post rig's broadband runs alike."""

    plan: StepPlan
    dt: float
    n_steps: int
    table: np.ndarray
    sweep_hz: tuple[float, float]  # the chirp's sweep, the band widened by CHIRP_EXTEND

    @classmethod
    def plan_for(cls, system, drive: BroadbandDrive, seed, fs: float, band: tuple) -> DriveGrid:
        lo, hi, t_in, t_out = band
        f0, f1 = lo / CHIRP_EXTEND[0], hi * CHIRP_EXTEND[1]
        plan = plan_steps(system, fs, 2.0 * math.pi * f1)
        dt = 1.0 / (fs * plan.substeps)
        n_steps = (int(round(drive.duration_s * fs)) - 1) * plan.substeps
        t = np.arange(2 * n_steps + 1) * (dt / 2.0)
        table = drive_table(drive, seed, t, _taper(t, t[-1], t_in, t_out), (lo, hi, f0, f1))
        return cls(plan, dt, n_steps, table, (f0, f1))

    def integrate(self, system, U: np.ndarray, n_runs: int) -> np.ndarray:
        """The batch from rest under the inputs U (n_grid, runs, ·) on the half-step grid; its records."""
        h = self.dt / 2.0

        def u(tt: float) -> np.ndarray:
            return U[int(round(tt / h))]

        _, rec = self.plan.run(system.make_rhs(drive=u), np.zeros((n_runs, system.n_states)), self.dt,
                               self.n_steps, record_every=self.plan.substeps, observe=_observer(system, u))
        _check_finite(rec, "broadband")
        return rec


def simulate_broadband(cfg: RigConfig, mass_config: int, arrangement: str | None = None,
                       mean_pressure: float | None = None, *, run: RigRun | None = None,
                       drive: BroadbandDrive | None = None, **kw) -> tuple[Recording, dict]:
    """Broadband recording (format version 2): `drive.n_runs` runs of `drive.duration_s`, the left wheel
    driven by a tapered random (RMS `amplitude`) or chirp (peak `amplitude`) displacement over `band_hz`,
    integrated as one batch from rest.  Channels: the four accelerometers, `drive`, then any other extra
    channels.  `run` (default: at `BROADBAND_FS`) and keywords as in `simulate_free_decay`.
    Returns (recording, truth)."""
    run, drive = settings_from(run or RigRun(fs=BROADBAND_FS), drive or BroadbandDrive(), kw)
    opts = run.options or RigOptions()
    extra = tuple(dict.fromkeys(("drive", *check_extra_channels(run.extra_channels))))
    fs, amplitude, excitation, n_runs = run.fs, drive.amplitude, drive.excitation, drive.n_runs
    lo, hi, t_in, t_out = _broadband_band(drive, fs)
    setup = resolve_setup(cfg, mass_config, arrangement, mean_pressure, run.effects, run.dampers_installed,
                          opts, run.pressure_source, run.laws)
    omega_ref = 2.0 * math.pi * (opts.mount_loss_reference_hz or 3.0)
    system = build_system(setup, opts, prescribe_left_wheel=True, mount_loss_omega=omega_ref)
    std = _noise_std(run.noise_std)
    rng = np.random.default_rng(run.seed)
    grid = DriveGrid.plan_for(system, drive, run.seed, fs, (lo, hi, t_in, t_out))
    rec = grid.integrate(system, grid.table, n_runs)
    n_samples = int(round(drive.duration_s * fs))
    data = _channels(rec[:, :, :4], run.sprung_sensor_offset_m)
    gas_all, circ = (rec[:, :, 5:7], rec[:, :, 7:9]) if rec.shape[2] > 5 else (None, None)
    accs = _recorded(data, rec[:, :, 4], circ, std, rng, extra, setup.mean_pressure, run.seed)
    runs = [Run(acceleration=acc, excitation=excitation, band_hz=(lo, hi), amplitude_m=float(amplitude),
                name=f"{i:03d}") for i, acc in enumerate(accs)]
    what = f"RMS {amplitude * 1e3:g} mm" if excitation == "random" else f"peak {amplitude * 1e3:g} mm"
    root = _root(cfg, setup, "broadband", fs, run.sprung_sensor_offset_m,
                 f"virtual-rig broadband: left wheel {excitation} {lo:g}–{hi:g} Hz, {what}, {n_runs} runs of "
                 f"{n_samples / fs:g} s, mass config {mass_config}, {setup.arrangement}", extra)
    chirp = excitation == "chirp"
    truth = _truth("broadband", run.seed, cfg, setup, system, std, grid.dt, grid.plan, gas_all,
                   excitation=excitation, band_Hz=[lo, hi], amplitude_m=float(amplitude), n_runs=n_runs,
                   run_s=n_samples / fs, sweep=drive.sweep if chirp else None,
                   sweep_Hz=list(grid.sweep_hz) if chirp else None, taper_s=[t_in, t_out],
                   drive_rms_m=[float(np.sqrt(np.mean(rec[:, i, 4] ** 2))) for i in range(n_runs)],
                   extra_channels_noise_std={c: EXTRA_NOISE[c] for c in extra},
                   mount_loss_reference_hz=omega_ref / (2 * math.pi))
    return Recording(**root, runs=runs), truth


def drive_table(drive: BroadbandDrive, seed: int, t: np.ndarray, w: np.ndarray,
                band: tuple[float, float, float, float]) -> np.ndarray:
    """[y, ẏ, ÿ] (n_grid, runs, 3) of every run's tapered drive on the grid `t` (taper `w`), the random
    drives from the seed's third stream; `band` = (f_lo, f_hi, chirp start, chirp end)."""
    lo, hi, f0, f1 = band
    drive_rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(2,)))
    if drive.excitation == "random":
        tables = [random_drive(t, (lo, hi), drive.amplitude, drive_rng) for _ in range(drive.n_runs)]
    else:
        tables = [chirp_drive(t, f0, f1, float(t[-1]), drive.amplitude, drive.sweep)] * drive.n_runs
    return np.stack([_apply_taper(y, w).T for y in tables], axis=1)


def _broadband_band(drive: BroadbandDrive, fs: float) -> tuple[float, float, float, float]:
    """The band (f_lo, f_hi) Hz and the taper's lengths in and out (s) of a broadband drive, checked."""
    lo, hi = (float(b) for b in drive.band_hz)
    if drive.excitation not in ("random", "chirp"):
        raise InputError("--excitation", f"{drive.excitation!r}: expected random or chirp")
    if drive.sweep not in ("log", "linear"):
        raise InputError("--sweep", f"{drive.sweep!r}: expected log or linear")
    if not (0 < lo < hi and CHIRP_EXTEND[1] * hi < fs / 2):
        raise InputError("--band", f"need 0 < low < high < {fs / 2 / CHIRP_EXTEND[1]:.4g} Hz "
                         f"(Nyquist/{CHIRP_EXTEND[1]:g}), got {lo:g}–{hi:g} Hz")
    if not drive.amplitude > 0:
        raise InputError("--amplitude", f"amplitude must be positive, got {drive.amplitude:g}")
    if drive.n_runs < 1:
        raise InputError("--runs", f"need at least one run, got {drive.n_runs}")
    t_in, t_out = (2.0 / lo, 2.0 / lo) if drive.excitation == "random" else (CHIRP_EXTEND[0] / lo, 10.0 / hi)
    if drive.duration_s < 2.0 * (t_in + t_out):
        raise InputError("--duration", f"{drive.duration_s:g} s is too short for a {lo:g} Hz band edge "
                         f"(at least {2.0 * (t_in + t_out):.3g} s)")
    return lo, hi, t_in, t_out
