"""The plug-in test: an effect none of the built-ins is, written in one file outside the package and
registered through an entry point, is hidden by `his simulate` and named by `his diagnose`.

The effect is the seal leak of docs/effects-plugins.md (the test runs the docs' code block as it stands):
a laminar leak Q = G (p_bore − p_annulus) across each piston seal.  Entry points are read when hiscli is
first imported, so `his` runs in subprocesses with the plug-in's directory on PYTHONPATH.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "effects-plugins.md"
CONDUCTANCE = 5e-11  # m³/(s Pa): the leak hidden in the campaign


def plugin_source() -> str:
    text = DOC.read_text(encoding="utf-8")
    m = re.search(r"<!-- seal_leak\.py.*?-->\s*```python\n(.*?)```", text, re.S)
    assert m, "docs/effects-plugins.md lost its seal_leak.py block"
    return m.group(1)


@pytest.fixture(scope="module")
def plugin_dir(tmp_path_factory) -> Path:
    """seal_leak.py plus a minimal dist-info that registers it under the entry-point group hiscli.effects."""
    d = tmp_path_factory.mktemp("plugin")
    (d / "seal_leak.py").write_text(plugin_source(), encoding="utf-8")
    info = d / "seal_leak_plugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: seal-leak-plugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[hiscli.effects]\nseal_leak = seal_leak:EFFECT\n")
    return d


def his(*args, plugin: Path | None = None, timeout: float = 900) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env.pop("PYTHONPATH", None)
    if plugin is not None:
        env["PYTHONPATH"] = str(plugin)
    cmd = [sys.executable, "-c", "from hiscli.cli.main import entry; entry()", *map(str, args)]
    return subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout, cwd=ROOT)


@pytest.mark.slow
def test_plugin_is_registered_only_when_installed(plugin_dir, tmp_path, config_path):
    args = ("simulate", config_path, "--kind", "free-decay", "--mass-config", "1", "--effect",
            "seal_leak:conductance=1e-10", "--out", tmp_path / "x.h5")
    r = his(*args)
    assert r.returncode == 2 and "unknown effect 'seal_leak'" in r.stderr and not (tmp_path / "x.h5").exists()
    r = his("simulate", "--help", plugin=plugin_dir)
    assert r.returncode == 0 and "seal_leak: conductance" in r.stdout
    # the plug-in's schema validates its parameters like a built-in's
    r = his(*args[:-2], "--effect", "seal_leak:conductance=-1", "--out", tmp_path / "x.h5", plugin=plugin_dir)
    assert r.returncode == 2 and "conductance" in r.stderr and len(r.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_simulate_hides_the_plugin_effect_and_diagnose_names_it(plugin_dir, tmp_path, config_path):
    """Three anti-oppositional sweeps (15, 20, 25 bar; 20 bar held out) with the leak hidden: the diagnosis
    names `seal_leak`, fits its conductance and brings the held-out gap to the noise."""

    def sweep(bar: int) -> Path:
        out = tmp_path / f"leak_{bar}bar.h5"
        r = his("simulate", config_path, "--kind", "stepped-sine", "--mass-config", "4", "--arrangement",
                "anti-oppositional", "--pressure", f"{bar} bar", "--effect",
                f"seal_leak:conductance={CONDUCTANCE}", "--sample-rate", "200", "--seed", str(bar),
                "--out", out, plugin=plugin_dir)
        assert r.returncode == 0, r.stderr
        return out

    with ThreadPoolExecutor(max_workers=2) as pool:
        files = list(pool.map(sweep, (15, 20, 25)))
    truth = json.loads(files[0].with_name("leak_15bar.truth.json").read_text())
    assert truth["effects"] == {"seal_leak": {"conductance": CONDUCTANCE}}
    for f in files:  # the analysis must not see the truth
        f.with_name(f.stem + ".truth.json").unlink()
    out = tmp_path / "diagnosis"
    r = his("diagnose", config_path, *files, "--no-figures", "--out", out, plugin=plugin_dir)
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["outcome"] == "named" and s["named_effects"] == ["seal_leak"], s["named_effects"]
    assert s["effects"]["seal_leak"]["conductance"] == pytest.approx(CONDUCTANCE, rel=0.02)
    # the held-out gap: from far above the noise to the noise
    assert s["epsilon_before"] > 100 * s["epsilon_noise"]
    assert s["epsilon_after"] < 3 * s["epsilon_noise"]
    # the config written back holds the effect under its own name
    assert "seal_leak" in (out / "config_out.yaml").read_text()


RIG_VS_MODEL = """
import json, sys
import numpy as np
from hiscli.config import load_config
from hiscli.diagnosis.effects import with_effects
from hiscli.model import halfcar_from_config
from hiscli.rig import simulate_stepped_sine

cfg = load_config(sys.argv[1])
freqs = np.array([1.5, 3.0, 5.0, 9.0, 12.0])
out = {}
for arr in ("anti-oppositional", "anti-synchronous"):
    fx = {"seal_leak": {"conductance": float(sys.argv[2])}}
    rec, _ = simulate_stepped_sine(cfg, 4, arr, 20e5, amplitude=1e-4, noise_std=0.0, fs=200.0,
                                   frequencies_hz=freqs, effects=fx)
    rig = []
    for step in rec.steps:
        a = step.acceleration
        t = np.arange(a.shape[0]) / rec.sample_rate_Hz
        w = 2 * np.pi * step.frequency_hz
        X = np.column_stack([np.ones_like(t), np.cos(w * t), np.sin(w * t)])
        bounce, roll = rec.bounce_roll(a)
        amp = [abs(complex(*np.linalg.lstsq(X, y, rcond=None)[0][1:])) for y in
               (rec.channel(a, "wheel_left"), rec.channel(a, "wheel_right"), bounce, roll)]
        rig.append([v / amp[0] for v in amp[1:]])
    om = 2 * np.pi * freqs
    fd = halfcar_from_config(with_effects(cfg, fx), 4, arr, 20e5).transmissibility(om).magnitudes()
    nominal = halfcar_from_config(cfg, 4, arr, 20e5).transmissibility(om).magnitudes()
    out[arr] = {"rig_over_model": (np.array(rig) / fd).tolist(),
                "model_over_nominal": (fd / nominal).tolist()}
print(json.dumps(out))
"""


@pytest.mark.slow
def test_plugin_rig_law_and_model_element_agree(plugin_dir, config_path):
    """The seal leak's two halves are independent: the rig's chamber bypass (a state per leak, exact
    descriptor form) and the model's chamber admittance Y = G Σ d dᵀ.  Their small-amplitude steady states
    agree within 0.1 %, where the leak moves |T| by tens of per cent."""
    env = {**os.environ, "PYTHONPATH": str(plugin_dir)}
    r = subprocess.run([sys.executable, "-c", RIG_VS_MODEL, str(config_path), str(CONDUCTANCE)], env=env,
                       capture_output=True, text=True, timeout=900, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    for arr, res in json.loads(r.stdout).items():
        ratio, effect = np.array(res["rig_over_model"]), np.array(res["model_over_nominal"])
        assert np.abs(ratio - 1).max() < 1e-3, (arr, ratio)
        assert np.abs(effect - 1).max() > 0.2, (arr, effect)


@pytest.mark.slow
def test_broken_or_clashing_plugins_are_skipped_with_a_warning(tmp_path, config_path):
    (tmp_path / "bad_fx.py").write_text("raise RuntimeError('boom')\n")
    (tmp_path / "clash_fx.py").write_text(
        "from hiscli.effects.coulomb_friction import EFFECT\n"  # a built-in under another name
    )
    info = tmp_path / "bad_plugins-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: bad-plugins\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[hiscli.effects]\nbad = bad_fx:EFFECT\n"
                                           "friction2 = clash_fx:EFFECT\n")
    r = his("check-config", config_path, plugin=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "plug-in 'bad'" in r.stderr and "boom" in r.stderr
    assert "friction2" in r.stderr and "names must match" in r.stderr
