"""Effects beyond the nominal model, as plug-ins: one module per effect (schema, frequency-domain element,
virtual-rig law, diagnosis candidate), and a registry with entry points (group `hiscli.effects`).

See `hiscli.effects.base` for the interface and docs/effects-plugins.md for writing one.
"""

from hiscli.effects.base import Candidate, CandidateParam, Effect, FDElement, RigLaw
from hiscli.effects.registry import effects, get

__all__ = ["Candidate", "CandidateParam", "Effect", "FDElement", "RigLaw", "effects", "get"]
