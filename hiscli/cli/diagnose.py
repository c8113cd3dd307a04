"""`his diagnose`: find where model and measurement disagree, name the missing effect, show the gap shrink."""

from __future__ import annotations

from pathlib import Path

import click

from hiscli.cli.common import (
    config_argument,
    echo,
    echo_import_warnings,
    figures_option,
    load,
    out_option,
    output_folder,
    progress_bar,
    recordings_label,
    set_option,
)
from hiscli.output.folders import check_target


@click.command("diagnose")
@config_argument
@click.argument("recordings", nargs=-1, required=True, type=click.Path(dir_okay=False, path_type=Path))
@click.option("--fmax", type=float, default=20.0, show_default=True, help="Highest frequency used (Hz).")
@set_option
@figures_option
@out_option("diagnose")
def command(config, recordings, fmax, overrides, figures, out, force):
    """Diagnose what the model misses: outcome named, partial, ambiguous, unexplained or none.

    RECORDINGS are stepped-sine sweeps (HDF5 or transmissibility CSVs with an amplitude_m line), at
    several pressures or arrangements, and optionally free decays.  The baseline (k_v fitted; the gas
    law as a describing function at the drive amplitude) is compared with the data; candidate effects
    (the rig effects of the library, and the measurement chain per channel: sensor_gain, sensor_delay,
    sensor_offset_error) are screened, refitted with k_v and scored on whole sweeps held out from the
    fit.  `partial`: effects were named but the held-out gap stays; `remainder` says where it sits.
    Writes report.md, residual maps before and after, overlays, the candidate table, config_out.yaml
    (the rig config with the named effects: `his predict` with it reproduces the augmented curves) and
    summary.json.

    A vehicle topology config (stations:) takes post-rig sweeps (format version 3), held out by pressure
    or by drive pattern; its candidates are coulomb_friction, gas_polytropic, valve_nonlinearity,
    top_mount_compliance and the values its uncertain: block declares (recalibrate:<key>).

    \b
    Examples:
      his diagnose configs/uts-halfcar.yaml rig_data/valve_nonlinearity/*.h5
      his diagnose configs/uts-halfcar.yaml rig_data/nominal/stepped-sine_mc4_*.h5 --out runs/diag-nominal
    """
    from hiscli.api import diagnose
    from hiscli.config.topology import is_vehicle_config, load_vehicle_config
    from hiscli.diagnosis.results import printout

    # a bad config or --set before the output folder is looked at
    (load_vehicle_config if is_vehicle_config(config) else load)(config, overrides)
    out = output_folder(out, "diagnose", recordings_label(recordings))
    check_target(out, force)
    # one stage per recording read, the baseline, a screening and three refits per effect, the curves
    bar = progress_bar("diagnose", len(recordings) + 6, unit="stage")

    def progress(msg: str) -> None:
        if bar.n >= bar.total - 1:  # more forward steps than foreseen
            bar.total += 4
        bar.set_postfix_str(msg, refresh=False)
        bar.update(1)

    with bar:
        result = diagnose(config, recordings, fmax=fmax, overrides=overrides, progress=progress)
    diag = result.work
    for file, warnings in diag.data.import_warnings().items():
        echo_import_warnings(file, warnings)
    result.write(out, force=force, figures=figures)
    for line in printout(result, str(out)):
        echo(line)
