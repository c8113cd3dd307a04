"""`simulate`: recordings from the virtual rig (nonlinear time-domain simulation), or a whole DAQ test."""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from hiscli.api._common import rig_config
from hiscli.api.options import parse_pressure
from hiscli.config.topology import is_vehicle_config
from hiscli.effects.registry import effects as registered_effects
from hiscli.effects.registry import nearest
from hiscli.errors import InputError
from hiscli.output.provenance import jsonable, sha256_file
from hiscli.units import parse_quantity

WHAT = {"free-decay": "events", "stepped-sine": "steps", "broadband": "runs"}


@dataclass
class Simulation:
    """What `his simulate` makes: the recording and its truth (how it was made, which no analysis reads);
    for a DAQ test (`daq=`) the file, its import map and its truth are made by `write`."""

    kind: str
    recording: object | None  # hiscli.io.recording.Recording; None for a DAQ test
    truth: dict = field(default_factory=dict)
    _write: Callable[[Path, bool], dict] | None = None

    def write(self, path: str | Path, force: bool = False) -> None:
        """The recording (.h5) and `.truth.json` beside it, both or neither; a DAQ test as its format's
        file, `.map.yaml` and `.truth.json`.  An existing file is replaced only with `force`."""
        self.truth = self._write(Path(path), force)


def simulate(config, *, kind: str, mass_config: int | None = None, arrangement: str | None = None,
             pressure: str | None = None, effects=(), seed: int = 0, sample_rate: float = 500.0,
             noise: str | float = "0.02", amplitude: str = "2.6 mm", excitation: str = "random",
             sweep: str = "log", band: str = "0.5,20", duration: str = "60 s", n_runs: int = 4,
             extra_channels: str = "", daq: str | None = None, overrides=(), drive: str | None = None,
             n_events: int | None = None, frequencies: str | None = None) -> Simulation:
    """A free-decay, stepped-sine or broadband experiment on the virtual rig (`his simulate`), options as
    the CLI's (`effects` as `--effect` strings, `name:param=value,...`); `daq` (csv, tdms, uff, mdf) makes a
    whole DAQ test instead.  A vehicle topology config (top-level `stations:`) goes to the four-post rig
    (`simulate_vehicle`; `drive` its pattern, `n_events` its free decay's pushes).  `.write(path)` writes
    it."""
    if isinstance(config, str | Path) and is_vehicle_config(config):
        if frequencies is not None:
            raise InputError("--frequencies", "applies to the half-car rig's stepped sines")
        given = {"--mass-config": mass_config is not None, "--arrangement": arrangement is not None,
                 "--daq": daq is not None}
        return simulate_vehicle(config, kind=kind, drive=drive, pressure=pressure, effects=effects,
                                seed=seed, sample_rate=sample_rate, noise=noise, amplitude=amplitude,
                                overrides=overrides, given=given, extra_channels=extra_channels,
                                n_events=n_events,
                                broadband=dict(excitation=excitation, sweep=sweep, band=band,
                                               duration=duration, n_runs=n_runs))
    if mass_config is None:
        raise InputError("--mass-config", "is required for a half-car rig config")
    if n_events is not None:
        raise InputError("--events", "applies to vehicle topology configs (the half-car rig pushes 8 times)")
    if drive is not None:
        raise InputError("--drive", "applies to vehicle topology configs (the four-post rig); the half-car "
                         "rig drives its left wheel")
    steps = _frequency_steps(frequencies, kind, daq)
    if daq is not None:
        return _simulate_daq(daq, config, kind, mass_config, arrangement, pressure, effects, seed,
                             sample_rate, noise, amplitude, overrides, extra_channels)
    from hiscli.rig.experiments import simulate_broadband, simulate_free_decay, simulate_stepped_sine

    cfg, path = rig_config(config, overrides)
    p, noise_std, amp = _common_options(cfg, mass_config, pressure, noise, amplitude)
    if not 0 < sample_rate <= 100_000:
        raise InputError("--sample-rate", f"{sample_rate:g} Hz is out of range")
    fx = parse_effects(effects)
    common = dict(arrangement=arrangement, mean_pressure=p, seed=seed, fs=sample_rate, noise_std=noise_std,
                  effects=fx or None)
    common["extra_channels"] = tuple(c.strip() for c in extra_channels.split(",") if c.strip())
    if kind == "free-decay":
        rec, truth = simulate_free_decay(cfg, mass_config, **common)
    elif kind == "stepped-sine":
        rec, truth = simulate_stepped_sine(cfg, mass_config, amplitude=amp, **steps, **common)
    else:
        lo_hi, dur = _broadband_options(band, duration)
        rec, truth = simulate_broadband(cfg, mass_config, excitation=excitation, band_hz=lo_hi, amplitude=amp,
                                        duration_s=dur, n_runs=n_runs, sweep=sweep, **common)
    truth = {**truth, "config": _config_ref(path, overrides), "effects_requested": fx}
    sim = Simulation(kind, rec, truth)
    sim._write = lambda out, force: _write_recording(rec, truth, out, force)
    return sim


def simulate_vehicle(config, *, kind: str, drive: str | None, pressure: str | None = None, effects=(),
                     seed: int = 0, sample_rate: float = 500.0, noise: str | float = "0.02",
                     amplitude: str = "2.6 mm", overrides=(), given: dict | None = None,
                     broadband: dict | None = None, extra_channels: str = "", n_events: int | None = None
                     ) -> Simulation:
    """A free decay (a push at each station in turn), a stepped sine or broadband runs (the posts as the
    `drive` pattern: bounce, roll, pitch, warp or one station; `broadband`: excitation, sweep, band,
    duration, n_runs as `simulate`'s) of a vehicle config on the virtual four-post rig.  `pressure` sets
    every circuit's mean pressure but those set per circuit by `--set circuits.NAME.mean_pressure`;
    `extra_channels` "pressure" adds each circuit's junction pressure (`pressure_<circuit>`, Pa gauge);
    `n_events` the free decay's pushes (None: `hiscli.rig.post.experiments.vehicle_pushes`)."""
    from hiscli.config.topology import config_effects, load_vehicle_config
    from hiscli.io.vehicle_format import drive_pattern, station_positions
    from hiscli.rig.post.experiments import post_broadband, post_free_decay, post_stepped_sine
    from hiscli.rig.post.setup import circuit_pressures

    for opt, was in (given or {}).items():
        if was and opt not in ("--pressure",):
            raise InputError(opt, "applies to half-car rig configs, not to vehicle topology configs")
    path = Path(config)
    cfg = load_vehicle_config(path, overrides)
    keys = [o.split("=", 1)[0].strip().split(".") for o in overrides]
    kept = tuple(k[1] for k in keys if len(k) == 3 and k[0] == "circuits" and k[2] == "mean_pressure")
    pressures = circuit_pressures(cfg, parse_pressure(pressure) if pressure is not None else None, kept)
    if not 0 < sample_rate <= 100_000:
        raise InputError("--sample-rate", f"{sample_rate:g} Hz is out of range")
    noise_std, amp = _noise_and_amplitude(noise, amplitude)
    fx = {**config_effects(cfg), **parse_effects(effects)}  # the config's effects:, then --effect's
    extra = [c.strip() for c in extra_channels.split(",") if c.strip()]
    bad = sorted(set(extra) - {"pressure"})
    if bad:
        raise InputError("--extra-channels", f"unknown channel(s) {', '.join(bad)} (the four-post rig "
                         "records: pressure, each circuit's; the drive_<station> channels always)")
    common = dict(seed=seed, fs=float(sample_rate), noise_std=noise_std, effects=fx or None,
                  pressure_channels=bool(extra))
    if kind == "free-decay":
        if drive is not None:
            raise InputError("--drive", "a free decay pushes at each station in turn; --drive is for a "
                             "stepped sine or broadband runs")
        rec, truth = post_free_decay(cfg, pressures, **common, **({} if n_events is None else
                                                                    {"n_events": int(n_events)}))
    else:
        if n_events is not None:
            raise InputError("--events", "applies to a free decay (its pushes)")
        if drive is None:
            raise InputError("--drive", f"a {kind} run on the post rig needs a drive pattern (bounce, "
                             f"roll, pitch, warp or a station: {', '.join(cfg.stations)})")
        pattern = drive_pattern(drive, station_positions(cfg))
        if kind == "stepped-sine":
            rec, truth = post_stepped_sine(cfg, pattern, pressures, amplitude=amp, **common)
        else:
            bb = {**dict(excitation="random", sweep="log", band="0.5,20", duration="60 s", n_runs=4),
                  **(broadband or {})}
            lo_hi, dur = _broadband_options(bb["band"], bb["duration"])
            rec, truth = post_broadband(cfg, pattern, pressures, excitation=bb["excitation"], band_hz=lo_hi,
                                        amplitude=amp, duration_s=dur, n_runs=bb["n_runs"], sweep=bb["sweep"],
                                        **common)
    truth = {**truth, "config": _config_ref(path, overrides), "effects_requested": fx, "drive": drive}
    sim = Simulation(kind, rec, truth)
    sim._write = lambda out, force: _write_recording(rec, truth, out, force)
    return sim


def _config_ref(path: Path | None, overrides) -> dict:
    return {"file": str(path) if path else None, "sha256": sha256_file(path) if path else None,
            "overrides": list(overrides)}


def _common_options(cfg, mass_config: int, pressure, noise, amplitude) -> tuple:
    """(mean pressure or None, noise std, amplitude) from the options, checked."""
    if mass_config not in cfg.mass_configs:
        raise InputError("--mass-config", f"{mass_config} is not a mass config of this rig "
                         f"(has {sorted(cfg.mass_configs)})")
    p = parse_pressure(pressure) if pressure is not None else None
    return (p, *_noise_and_amplitude(noise, amplitude))


def _noise_and_amplitude(noise, amplitude) -> tuple[float, float]:
    """(noise std, amplitude) from the options, checked."""
    try:
        noise_std = parse_quantity(noise, "dimensionless") if isinstance(noise, str) else float(noise)
        amp = parse_quantity(amplitude, "length")
    except ValueError as exc:
        raise InputError("--noise/--amplitude", str(exc)) from None
    if noise_std < 0:
        raise InputError("--noise", "must not be negative")
    if amp <= 0:
        raise InputError("--amplitude", "must be positive")
    return noise_std, amp


def check_recording_target(out: Path, force: bool) -> None:
    """An .h5 recording, not replaced (nor its truth) without `force`."""
    from hiscli.rig.daq import truth_path

    if out.suffix not in (".h5", ".hdf5"):
        raise InputError(str(out), "the recording must be an .h5 file")
    if (out.exists() or truth_path(out).exists()) and not force:
        raise InputError(str(out), "exists (use --force to replace it)")


def _write_recording(rec, truth: dict, out: Path, force: bool) -> dict:
    """The recording and its truth, both or neither."""
    from hiscli.io.recording import write_recording
    from hiscli.rig.daq import truth_path

    check_recording_target(out, force)
    truth_file = truth_path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp_truth = truth_file.with_name(f".{truth_file.name}.tmp-{os.getpid()}")
    tmp_truth.write_text(json.dumps(jsonable(truth), indent=2) + "\n", encoding="utf-8")
    try:
        write_recording(rec, out)
    except BaseException:
        tmp_truth.unlink(missing_ok=True)
        raise
    os.replace(tmp_truth, truth_file)
    return truth


def _simulate_daq(fmt, config, kind, mass_config, arrangement, pressure, effects, seed, sample_rate, noise,
                  amplitude, overrides, extra_channels="") -> Simulation:
    """A DAQ test: the DAQ file, its import map and its truth (`rig.daq.write_daq_test`, at `write`); of
    the extra channels, the circuit pressures (a stepped sine's drive is always written)."""
    from hiscli.rig.daq import PRESSURES, write_daq_test
    from hiscli.rig.experiments import check_extra_channels

    if kind not in ("free-decay", "stepped-sine"):
        raise InputError("--daq", f"writes free-decay and stepped-sine tests, not {kind}")
    cfg, path = rig_config(config, overrides)
    if mass_config not in cfg.mass_configs:
        raise InputError("--mass-config", f"{mass_config} is not a mass config of this rig")
    p = parse_pressure(pressure) if pressure is not None else None
    try:
        noise_std = parse_quantity(noise, "dimensionless")
        amp = parse_quantity(amplitude, "length")
    except ValueError as exc:
        raise InputError("--noise/--amplitude", str(exc)) from None
    extra = check_extra_channels([c.strip() for c in extra_channels.split(",") if c.strip()])
    if kind == "free-decay" and "drive" in extra:
        raise InputError("--extra-channels", "a free decay has no drive (the pushes are by hand)")
    fx = parse_effects(effects)

    def write(out: Path, force: bool) -> dict:
        check_daq_target(fmt, out, force)
        return write_daq_test(
            fmt, out, cfg, kind, mass_config, arrangement=arrangement, mean_pressure=p, effects=fx,
            seed=seed, fs=float(sample_rate), noise_std=noise_std, amplitude=amp,
            truth_extra={"config": _config_ref(path, overrides), "effects_requested": fx},
            pressures=tuple(c for c in extra if c in PRESSURES))

    sim = Simulation(kind, None)
    sim._write = write
    return sim


def check_daq_target(fmt: str, out: Path, force: bool) -> None:
    """The DAQ file's suffix is its format's; it, its map and its truth are not replaced without `force`."""
    from hiscli.rig.daq import FORMAT_SUFFIX, map_path, truth_path

    if out.suffix.lower() != FORMAT_SUFFIX[fmt]:
        raise InputError(str(out), f"a {fmt} file must end in {FORMAT_SUFFIX[fmt]}")
    if any(t.exists() for t in (out, map_path(out), truth_path(out))) and not force:
        raise InputError(str(out), "exists (use --force to replace it)")


def parse_effects(items) -> dict:
    """`name:param=value[,param=value]` (repeatable) -> {name: {param: value}}; values keep their units.
    Names are those of the effect registry (built-ins and plug-ins); the values are validated later."""
    out: dict = {}
    known = registered_effects()
    for item in items:
        name, sep, rest = item.partition(":")
        name = name.strip()
        if not name:
            raise InputError("--effect", f"{item!r}: expected name:param=value")
        if name not in known:
            raise InputError("--effect", f"unknown effect {name!r}{nearest(name)}")
        params = out.setdefault(name, {})
        for part in filter(None, (p.strip() for p in rest.split(","))) if sep else ():
            key, eq, value = part.partition("=")
            if not eq or not key.strip():
                raise InputError("--effect", f"{item!r}: expected name:param=value")
            params[key.strip()] = value.strip()
    return out


def _frequency_steps(frequencies: str | None, kind: str, daq: str | None) -> dict:
    """--frequencies "START,STOP,STEP" as `SineSteps` fields ({}: the rig's programme, 0.5-20 Hz in
    0.25 Hz)."""
    if frequencies is None:
        return {}
    if kind != "stepped-sine" or daq is not None:
        raise InputError("--frequencies", "applies to a stepped sine recording (not a free decay, broadband "
                         "runs or a --daq test)")
    f0, f1, df = _frequencies_hz(frequencies, "--frequencies", "START,STOP,STEP")
    if not (0 < f0 <= f1 and df > 0):
        raise InputError("--frequencies", f"need 0 < START ≤ STOP and STEP > 0, got {frequencies!r}")
    return dict(f_start=f0, f_stop=f1, f_step=df)


def _frequencies_hz(text: str, option: str, form: str) -> list[float]:
    """`text` as comma-separated frequencies in Hz (numbers or unit strings), as many as `form` names."""
    parts = [p.strip() for p in text.split(",")]
    try:
        if len(parts) != form.count(",") + 1:
            raise ValueError(f"{text!r}: expected {form}")
        return [parse_quantity(p, "frequency") for p in parts]
    except ValueError as exc:
        raise InputError(option, str(exc)) from None


def _broadband_options(band: str, duration: str) -> tuple[tuple[float, float], float]:
    """--band "LOW,HIGH" (Hz, numbers or unit strings) and --duration (s)."""
    lo, hi = _frequencies_hz(band, "--band", "LOW,HIGH")
    try:
        dur = parse_quantity(duration, "time")
    except ValueError as exc:
        raise InputError("--duration", str(exc)) from None
    if not dur > 0:
        raise InputError("--duration", "must be positive")
    return (lo, hi), dur
