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
    r = his("diagnose", config_path, *files, "--out", out, plugin=plugin_dir)
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["outcome"] == "named" and s["named_effects"] == ["seal_leak"], s["named_effects"]
    assert s["effects"]["seal_leak"]["conductance"] == pytest.approx(CONDUCTANCE, rel=0.02)
    # the held-out gap: from far above the noise to the noise
    assert s["epsilon_before"] > 100 * s["epsilon_noise"]
    assert s["epsilon_after"] < 3 * s["epsilon_noise"]
    # the config written back holds the effect under its own name
    assert "seal_leak" in (out / "config_out.yaml").read_text()
