"""`his import --init SOURCE`: a commented import map skeleton from what a file holds.

The source section is the file's format and (CSV) the dialect found; each source channel is set against
the rig channel its name suggests (left/right, body/wheel, LVDT, pressure, in English and German) or,
for the remaining accelerometers, in file order, with the unit and rate as found.  The setup keys the file
cannot know are placeholders `<...>` that the map's validation refuses until they are filled in.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from hiscli.io.daq import Source, SourceOptions
from hiscli.io.types import CHANNELS

WORDS = {
    "left": {"left", "links", "l", "li", "gauche", "sx", "lh"},
    "right": {"right", "rechts", "r", "re", "droite", "dx", "rh"},
    "sprung": {"body", "sprung", "aufbau", "karosserie", "chassis", "caisse", "sm"},
    "wheel": {"wheel", "rad", "unsprung", "roue", "usm", "axle", "achse"},
    "drive": {"lvdt", "drive", "actuator", "aktor", "zylinder", "stroke", "displacement", "weg", "hub"},
    "pressure": {"pressure", "druck", "pression", "p"},
}
PLACEHOLDER = "<fill in>"


def _tokens(name: str) -> set[str]:
    return set(re.split(r"[^a-z0-9äöü]+", name.lower())) - {""}


def _rig_for(name: str, dim: str | None, taken: set[str]) -> str | None:
    """The rig channel a source channel's name and unit suggest, if it is not taken."""
    tok = _tokens(re.sub(r"[\[(].*$", "", name))
    if dim == "pressure" or (dim is None and tok & WORDS["pressure"]):
        for c in (["pressure_B"] if "b" in tok else ["pressure_A"] if "a" in tok else []) + \
                ["pressure_A", "pressure_B"]:
            if c not in taken:
                return c
        return None
    if dim == "length" or (dim in (None, "voltage") and tok & WORDS["drive"]):  # not an angle's "Weg"
        return "drive" if "drive" not in taken else None
    side = "left" if tok & WORDS["left"] else "right" if tok & WORDS["right"] else None
    part = "sprung" if tok & WORDS["sprung"] else "wheel" if tok & WORDS["wheel"] else None
    rig = f"{part}_{side}" if side and part else None
    return rig if rig and rig not in taken and dim in ("acceleration", "voltage", None) else None


def assign(src: Source) -> tuple[dict[str, tuple[str, str]], list[str]]:
    """({rig channel: (source channel, why)}, unused source channels)."""
    from hiscli.io.importmap import unit_dimension

    out: dict[str, tuple[str, str]] = {}
    rest = []
    for name, ch in src.channels.items():
        rig = _rig_for(name, unit_dimension(ch.unit), set(out))
        if rig:
            out[rig] = (name, "by its name")
        else:
            rest.append(name)
    unused = []
    for name in rest:
        dim = unit_dimension(src.channels[name].unit)
        free = [c for c in CHANNELS if c not in out]
        if free and dim in ("acceleration", "voltage", None):
            out[free[0]] = (name, "in file order")
        else:
            unused.append(name)
    return out, unused


def _q(text: str) -> str:
    return json.dumps(str(text), ensure_ascii=False)  # a JSON string is a YAML double-quoted scalar


def _source_lines(src: Source, opts: SourceOptions) -> list[str]:
    lines = ["source:", f"  format: {src.format}"]
    if src.format == "csv":
        if opts.delimiter not in (None, ","):
            lines.append(f"  delimiter: {_q(opts.delimiter)}")
        if opts.decimal != ".":
            lines.append(f"  decimal: {_q(opts.decimal)}")
        if opts.encoding not in ("utf-8", "utf8"):
            lines.append(f"  encoding: {opts.encoding}          # guessed: the file is not UTF-8")
        if opts.skip_rows:
            lines.append(f"  skip_rows: {opts.skip_rows}            # preamble lines before the header row")
        if opts.time_column:
            lines.append(f"  time_column: {_q(opts.time_column)}  # in time_unit, else its [unit], else s")
        else:
            lines.append(f"  sample_rate: {PLACEHOLDER}     # no time column found, e.g. 500 Hz")
    rates = sorted({round(ch.rate_hz, 6) for ch in src.channels.values() if ch.rate_hz})
    if len(rates) > 1:
        lines.append(f"  resample: true             # the rates differ: {', '.join(map(str, rates))} Hz")
    return lines


def skeleton(src: Source, opts: SourceOptions) -> str:
    """The commented map skeleton (YAML text) for source `src` read with `opts`."""
    chans, unused = assign(src)
    stepped = "drive" in chans and all(c in chans for c in CHANNELS)
    rate = {f"{ch.rate_hz:g} Hz" for ch in src.channels.values() if ch.rate_hz} or {"unknown"}
    name = Path(src.path).name
    lines = [f"# import map for {name}, written by `his import --init` from what the file holds",
             f"# ({len(src.channels)} channels, rate {', '.join(sorted(rate))}).  Check every channel and",
             f"# unit, fill in each {PLACEHOLDER}, then: his import MAP.yaml {name} --out REC.h5",
             *_source_lines(src, opts),
             "channels:                    # rig channel -> source channel (scale: -1: mounted upside down)"]
    for rig in [c for c in (*CHANNELS, "drive", "pressure_A", "pressure_B") if c in chans]:
        name, why = chans[rig]
        ch = src.channels[name]
        unit = f", unit: {_q(ch.unit)}" if ch.unit else ""
        sens = f", sensitivity: {_q(PLACEHOLDER)}" if ch.unit.strip() in ("V", "mV") else ""
        lines.append(f"  {rig}: {{from: {_q(name)}{unit}{sens}}}  # {why}: check; "
                     f"{len(ch.values)} samples")
    for name in unused:
        ch = src.channels[name]
        lines.append(f"  # {re.sub(r'[^A-Za-z0-9_]+', '_', name).strip('_') or 'extra'}: "
                     f"{{from: {_q(name)}, unit: {_q(ch.unit or 'SI')}}}  # not mapped")
    lines += ["setup:",
              f"  kind: {'stepped-sine' if stepped else 'free-decay'}"
              "             # free-decay (pushes) or stepped-sine (a sweep)",
              f"  arrangement: {PLACEHOLDER}     # anti-oppositional | anti-synchronous | none",
              "  dampers_installed: true",
              f"  mass_config: {PLACEHOLDER}     # the mass config's number in the rig config",
              f"  mean_pressure: {PLACEHOLDER}   # gauge, e.g. 20 bar",
              f"  sprung_sensor_offset: {PLACEHOLDER}  # e.g. 0.6 m"]
    if stepped:
        lines.append("  # amplitude: 2.6 mm          # only without a drive channel")
    return "\n".join(lines) + "\n"
