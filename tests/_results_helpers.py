"""Reading a command's summary.json back through its typed result, for the contract tests."""

from __future__ import annotations

import json
from pathlib import Path

from hiscli.output.provenance import jsonable


def load_checked(path: Path, cls, contract: dict):
    """`cls.load(path)`, checking that the model gives back every key of the file (nothing lost, nothing
    added: the file is the model's `summary()`) and that the contract's keys are there.

    `contract` maps a top-level key to the keys each of its items (a list) or it (a dict) must have,
    or to None for a key that must only be present."""
    raw = json.loads(Path(path).read_text(encoding="utf-8"))
    result = cls.load(path)
    assert jsonable(result.summary()) == raw
    for key, inner in contract.items():
        assert key in raw, key
        items = raw[key] if isinstance(raw[key], list) else [raw[key]]
        for item in items if inner else ():
            assert set(inner) <= set(item), (key, set(inner) - set(item))
    return result


# a 2 × 2 predict study of mass config 4 over mean pressure and gas volume (prefix it with `config: PATH`)
GRID_STUDY = """setup: {mass_config: 4, arrangement: anti-oppositional}
design:
  grid:
    hydraulics.mean_pressure: {from: 10 bar, to: 30 bar, num: 2}
    hydraulics.accumulator.gas_volume: {from: 160 cm^3, to: 320 cm^3, num: 2}
task: {kind: predict, fmax: 20 Hz, frequencies: 100}
chunk: 2
"""
