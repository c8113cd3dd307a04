"""The virtual rig: a nonlinear time-domain simulation of the half-car + HIS, batched over runs.

It shares only the configuration with the frequency-domain model (`hiscli.model`) and never imports it.

    simulate_free_decay(cfg, mass_config, arrangement, mean_pressure, run=RigRun(...), pushes=Pushes(...))
    simulate_stepped_sine(cfg, mass_config, ..., run=..., steps=SineSteps(...))
    simulate_broadband(cfg, mass_config, ..., run=..., drive=BroadbandDrive(...))   (format version 2)

each -> (Recording, truth); the settings' fields may be given as keywords instead (`seed=3, n_events=2`).
"""

from hiscli.rig.broadband import simulate_broadband
from hiscli.rig.equations import RigOptions, RigSystem, Setup, build_system, merge_effects, resolve_setup
from hiscli.rig.experiments import ramped_sine_drive, simulate_free_decay, simulate_stepped_sine
from hiscli.rig.integrate import rk4
from hiscli.rig.settings import BroadbandDrive, Pushes, RigRun, SineSteps

__all__ = ["BroadbandDrive", "Pushes", "RigOptions", "RigRun", "RigSystem", "Setup", "SineSteps",
           "build_system", "merge_effects", "ramped_sine_drive", "resolve_setup", "rk4", "simulate_broadband",
           "simulate_free_decay", "simulate_stepped_sine"]
