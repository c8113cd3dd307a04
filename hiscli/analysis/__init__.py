"""Pure numerics on rig recordings: free-decay modal identification and stepped-sine processing.

- `analyse_free_decay(rec, where)` → `FreeDecayResult` (bounce and roll ω_n, ζ per event, mean and std)
- `process_stepped_sine(rec, where)` → `SteppedSineResult` (transmissibilities relative to the left wheel)

Angular frequencies are rad/s throughout; Hz appears only as `frequency_hz` inputs and table columns.
"""

from hiscli.analysis.decay import (
    DecayFit,
    FreeDecayResult,
    analyse_free_decay,
    clipping_problem,
    find_impulse,
    fit_event,
    seed_poles,
)
from hiscli.analysis.stepped_sine import (
    HarmonicFit,
    SteppedSineResult,
    harmonic_fit,
    process_stepped_sine,
)

__all__ = [
    "DecayFit",
    "FreeDecayResult",
    "HarmonicFit",
    "SteppedSineResult",
    "analyse_free_decay",
    "clipping_problem",
    "find_impulse",
    "fit_event",
    "harmonic_fit",
    "process_stepped_sine",
    "seed_poles",
]
