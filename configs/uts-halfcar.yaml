# The UTS half-car rig of record (docs/specs/rig-of-record.md).
# Sources: mechanics from the paper's Tables 1-2; cylinder bore and effective gas volume calibrated to
# the paper's Table 3; rod from the 4.6 mm ride-height change; fluid and gas process are assumptions of record.
# Quantities take unit strings or plain SI numbers.  Pressures are gauge.
name: UTS half-car rig (Smith & Zhang)

mechanics:
  half_track: 0.75 m                     # b, c.g. to each strut
  unsprung_mass: {left: 51.1 kg, right: 51.1 kg}
  unsprung_mass_without_hydraulics: {left: 49.4 kg, right: 49.4 kg}
  suspension_stiffness: {left: 20.6 kN/m, right: 20.4 kN/m}
  suspension_damping: {left: 0 N*s/m, right: 0 N*s/m}
  tyre_stiffness: {left: 182.8 kN/m, right: 185.6 kN/m}
  tyre_damping: {left: 0 N*s/m, right: 0 N*s/m}

mass_configs:
  1: {sprung_mass: 648.8 kg, roll_inertia: 347.4 kg*m^2,
      sprung_mass_without_hydraulics: 645.7 kg, roll_inertia_without_hydraulics: 345.6 kg*m^2}
  2: {sprung_mass: 648.8 kg, roll_inertia: 271.7 kg*m^2,
      sprung_mass_without_hydraulics: 645.7 kg, roll_inertia_without_hydraulics: 269.9 kg*m^2}
  3: {sprung_mass: 648.8 kg, roll_inertia: 159.3 kg*m^2,
      sprung_mass_without_hydraulics: 645.7 kg, roll_inertia_without_hydraulics: 157.6 kg*m^2}
  4: {sprung_mass: 599.6 kg, roll_inertia: 261.3 kg*m^2}

hydraulics:
  arrangement: anti-oppositional         # or anti-synchronous, or none
  mean_pressure: 10 bar                  # gauge
  line_model: rl                         # distributed | linear_friction | lumped | rl (rig-of-record calibration: rl)
  lumped_segments: 1
  fluid:
    density: 870 kg/m^3
    viscosity: 0.028 Pa*s
    bulk_modulus: 1.5 GPa
  cylinder:                              # chambers: 1 left annulus, 2 left bore, 3 right annulus, 4 right bore
    bore: 30.1 mm
    rod: 10.4 mm
    dead_volume: 0 cm^3
    stroke: 0 mm
  components:
    cylinder_valve: {type: valve, loss_coefficient: 2.665e9 kg/s/m^4}
    hose_1: {type: hose, bore: 12.7 mm, length: 300 mm, bulk_modulus: 0.5 GPa}
    hose_2: {type: hose, bore: 12.7 mm, length: 500 mm, bulk_modulus: 0.5 GPa}
    steel_pipe: {type: pipe, bore: 13.3 mm, length: 500 mm}
  accumulator:
    shell_volume: 320 cm^3
    gas_volume: 241 cm^3                 # effective, at precharge (calibrated)
    precharge: 2 bar                     # gauge
    polytropic_index: 1.4
    valve: null                          # no accumulator damper valve: k_v,acc = 0
  circuits:                              # each branch from its chamber to the three-way junction
    A: {left: [cylinder_valve, hose_1], right: [cylinder_valve, hose_2, steel_pipe]}
    B: {left: [cylinder_valve, hose_1], right: [cylinder_valve, hose_2, steel_pipe]}

effects: {}

# What a lab typically gets wrong (docs/specs/rig-of-record.md): the values `his diagnose` may recalibrate
# (candidates recalibrate:<key>), each range a lab's honest uncertainty, not a search box.
uncertain:
  mass_configs.*.sprung_mass: ±3 %                      # weighed with the hydraulics partly fitted
  mass_configs.*.roll_inertia: ±10 %                    # from a pendulum test or a CAD estimate
  mechanics.suspension_stiffness.*: ±10 %               # static load-deflection, not at the test frequencies
  mechanics.tyre_stiffness.*: ±10 %
  mechanics.suspension_damping.*: 0 .. 2 kN*s/m         # taken as zero in the paper; rubber and pads dissipate
  mechanics.tyre_damping.*: 0 .. 2 kN*s/m
  hydraulics.circuits.*.accumulator.gas_volume: ±50 %   # a precharge leaks; the circuits lose gas apart
  sprung_sensor_offset: ±5 cm                           # measured by tape (bounds sensor_offset_error)
