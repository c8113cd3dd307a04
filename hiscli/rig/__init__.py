"""The virtual rig: a nonlinear time-domain simulation of the half-car + HIS, batched over runs.

It shares only the configuration with the frequency-domain model (`hiscli.model`) and never imports it.

    simulate_free_decay(cfg, mass_config, ...)   -> (Recording, truth)
    simulate_stepped_sine(cfg, mass_config, ...) -> (Recording, truth)
    simulate_broadband(cfg, mass_config, ...)    -> (Recording, truth)   (format version 2)
"""

from hiscli.rig.equations import RigOptions, RigSystem, Setup, build_system, merge_effects, resolve_setup
from hiscli.rig.experiments import (
    ramped_sine_drive,
    simulate_broadband,
    simulate_free_decay,
    simulate_stepped_sine,
)
from hiscli.rig.integrate import rk4

__all__ = ["RigOptions", "RigSystem", "Setup", "build_system", "merge_effects", "ramped_sine_drive",
           "resolve_setup", "rk4", "simulate_broadband", "simulate_free_decay", "simulate_stepped_sine"]
