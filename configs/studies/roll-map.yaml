# his study configs/studies/roll-map.yaml --out results/study/roll-map
# The anti-oppositional roll mode of the UTS rig (mass config 4) over mean pressure x effective gas volume:
# 21 x 17 = 357 points of `his predict` (modes, transmissibility peaks, quasi-static stiffness).
name: AO roll mode over mean pressure and gas volume
config: ../uts-halfcar.yaml
setup: {mass_config: 4, arrangement: anti-oppositional}
design:
  grid:
    hydraulics.mean_pressure: {from: 10 bar, to: 30 bar, num: 21}
    hydraulics.accumulator.gas_volume: {from: 160 cm^3, to: 320 cm^3, num: 17}
task: {kind: predict, fmax: 20 Hz, frequencies: 400}
chunk: 25
