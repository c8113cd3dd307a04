"""`his report` end to end: a results tree made by the real commands, one self-contained HTML page."""

from __future__ import annotations

import base64
import io
import json
import re
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote

import matplotlib

matplotlib.use("Agg")
import matplotlib.image as mpimg  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402

from hiscli.report.html import build_report, find_output_folders, pipe_table_to_html  # noqa: E402

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def tree(tmp_path_factory, config_path) -> Path:
    """predict, fit-free and fit-forced run in-process, plus hand-made diagnose and other folders."""
    from hiscli.cli.main import main

    root = tmp_path_factory.mktemp("results")
    paper = config_path.parents[1] / "data" / "paper-table3.csv"
    runs = [["predict", config_path, "--mass-config", "4", "--pressure", "15 bar", "--pressure", "25 bar",
             "--points", "60", "--out", root / "predict" / "mc4"],
            ["fit-free", config_path, paper, "--out", root / "fit-free" / "paper"]]
    for args in runs:
        assert main([str(a) for a in args]) == 0, args
    # a measured transmissibility CSV (here: the model's own) for fit-forced
    tr = pd.read_csv(root / "predict" / "mc4" / "transmissibility.csv")
    meas = root.parent / f"{root.name}-inputs" / "ao15.csv"
    meas.parent.mkdir()
    with open(meas, "w") as fh:
        fh.write("# arrangement: anti-oppositional\n# mass_config: 4\n# mean_pressure_Pa: 1.5e6\n")
        tr[["frequency_Hz", "wheel_right", "bounce", "roll"]].iloc[::3].to_csv(fh, index=False)
    assert main(["fit-forced", str(config_path), str(meas), "--out", str(root / "fit-forced" / "ao15")]) == 0
    # diagnose (written by another module) as the contract describes it; a space in the folder name
    diag = root / "diagnose" / "campaign one"
    diag.mkdir(parents=True)
    (diag / "summary.json").write_text(json.dumps({
        "command": "diagnose", "outcome": "named", "named_effects": ["top_mount_compliance"],
        "effects": {"top_mount_compliance": {"stiffness": 6.1e6}}, "k_v": 2.66e9,
        "candidates": [{"name": "top_mount_compliance", "params": {"stiffness": 6.1e6}, "epsilon": 1.2e-4,
                        "delta_aicc": -42.0, "accepted": True, "unknown_key": [1, 2]}],
        "epsilon_before": 3.4e-3, "epsilon_after": 1.3e-4, "epsilon_noise": 1e-4, "config_out": "x.yaml",
        "future_key": {"a": 1},
        "provenance": {"version": "9.9", "command_line": ["his", "diagnose", "c.yaml"], "inputs": []}}))
    fig, ax = plt.subplots(figsize=(2, 1.5))
    ax.plot([0, 1], [1, 0])
    fig.savefig(diag / "gap.png")
    plt.close(fig)
    # the command's own write-up (not a table): headings, a list, a table, an image link, raw HTML
    (diag / "report.md").write_text("# Diagnosis: **named**\n\nThe gap <script>x</script> closes.\n\n"
                                    "- top mounts added\n- ε fell\n\n| a | b |\n|---|---|\n| 1 | 2 |\n\n"
                                    "![the gap](gap.png)\n")
    # an unknown command with a pipe table that has no CSV twin, and a hidden half-written folder
    other = root / "misc"
    other.mkdir()
    (other / "summary.json").write_text('{"command": "calibrate-sensors", "gain": 1.5, "nested": {"x": 1}}')
    (other / "notes.md").write_text("Sensor gains\n\n| sensor | gain |\n|:--|--:|\n| a \\| b | 1.5 |\n")
    hidden = root / "predict" / ".mc9.tmp-123"
    hidden.mkdir()
    (hidden / "summary.json").write_text("{half")
    return root


class Page(HTMLParser):
    def __init__(self):
        super().__init__()
        self.tags, self.imgs, self.refs, self.ids, self.text = set(), [], [], set(), []

    def handle_starttag(self, tag, attrs):
        self.tags.add(tag)
        a = dict(attrs)
        if tag == "img":
            self.imgs.append(a.get("src", ""))
        for k, v in attrs:
            if k in ("src", "href") and v is not None:
                self.refs.append(v)
            if k == "id":
                self.ids.add(v)
            assert not k.startswith("on"), (tag, k)

    def handle_data(self, data):
        self.text.append(data)


def _pngs(root: Path) -> list[Path]:
    return [p for p in root.rglob("*.png") if "report" not in p.parts and not any(
        q.startswith(".") for q in p.relative_to(root).parts)]


@pytest.mark.slow
def test_report_is_one_self_contained_page(run_his, tree):
    rep = tree / "report"
    code, out, err = run_his("report", tree, "--out", rep)
    assert code == 0, err
    assert "5 output folder(s)" in out
    html_text = (rep / "report.html").read_text(encoding="utf-8")
    page = Page()
    page.feed(html_text)
    assert not page.tags & {"script", "link", "iframe", "object", "embed"}
    assert "http://" not in html_text and "https://" not in html_text
    assert not [r for r in page.refs if re.match(r"(?i)\s*(https?:|//|file:)", r)]
    # every figure embedded, decodable as a PNG
    assert len(page.imgs) == len(_pngs(tree)) >= 5
    for src in page.imgs:
        assert src.startswith("data:image/png;base64,"), src[:40]
        data = base64.b64decode(src.split(",", 1)[1], validate=True)
        assert data.startswith(PNG)
        assert mpimg.imread(io.BytesIO(data), format="png").ndim == 3
    # links are in-page anchors that exist
    for r in page.refs:
        if not r.startswith("data:"):
            assert r.startswith("#") and r[1:] in page.ids, r
    text = "".join(page.text)
    folders = ["predict/mc4", "fit-free/paper", "fit-forced/ao15", "diagnose/campaign one", "misc"]
    for rel in folders:
        assert rel in text, rel
    # workflow order of the sections, and some key results
    sections = ("predict", "fit-free", "fit-forced", "diagnose", "other")
    starts = [html_text.index(f'id="sec-{s}"') for s in sections]
    assert starts == sorted(starts)
    ff = json.loads((tree / "fit-forced" / "ao15" / "summary.json").read_text())
    assert f"{ff['theory2']['k_v'] / 1e9:.4g}" in text
    assert "top_mount_compliance" in text and "ΔAICc" in text and "named" in text
    assert "roll" in text and "wheel_hop_in_phase" in text
    assert "a | b" in text  # the pipe table without CSV, escaped pipe kept
    assert "Diagnosis: named" in text and "top mounts added" in text  # the write-up, rendered
    assert "<script>x</script>" in text  # its raw HTML shown as text, not run
    assert "Provenance" in text and ff["provenance"]["config"]["sha256"] in text
    # the page opens with the findings; the top mount is given as a stiffness with its unit
    assert html_text.index('id="findings"') < html_text.index('id="sec-predict"')
    assert "stiffness 6.1 × 10⁶ N/m per strut" in text and "HIS results: " not in text
    assert f"{ff['theory2']['k_v'] / 1e9:.4g} × 10⁹ kg s⁻¹ m⁻⁴" in text
    # a section opens with its verdict, then its figures; tables come after, folded
    diag_at = html_text.index('id="f-diagnose-campaign-one"')
    sec = html_text[diag_at:]
    assert sec.index('class="verdict') < sec.index("<img") < sec.index("<details")
    assert "lm_score" not in text and "delta_aicc" not in text
    summary = json.loads((rep / "summary.json").read_text())
    assert summary["command"] == "report" and len(summary["folders"]) == 5
    from _results_helpers import load_checked

    from hiscli.report.results import ReportResult

    res = load_checked(rep / "summary.json", ReportResult, {"folders": ("path", "command"), "files": None})
    assert list(res.table().path) == folders and res.plot().axes

    # the Markdown twin links every figure by a relative path that exists
    md = (rep / "report.md").read_text(encoding="utf-8")
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)
    assert len(links) == len(_pngs(tree))
    for link in links:
        assert not Path(unquote(link)).is_absolute()
        p = (rep / unquote(link)).resolve()
        assert p.is_file() and p.read_bytes().startswith(PNG), link
    for rel in folders:
        assert f"### {rel}" in md
    assert "[`report.md`](../diagnose/campaign%20one/report.md)" in md

    # an existing report is not overwritten without --force; with --force it is, and skips itself
    code, _, err = run_his("report", tree, "--out", rep)
    assert code == 2 and "exists" in err and len(err.strip().splitlines()) == 1
    code, out, _ = run_his("report", tree, "--out", rep, "--force")
    assert code == 0 and "5 output folder(s)" in out
    # --force never replaces the results, nor a folder holding results
    for target in (tree, tree.parent, tree / "predict"):
        code, _, err = run_his("report", tree, "--out", target, "--force")
        assert code == 2 and len(err.strip().splitlines()) == 1, (target, err)
    assert (tree / "predict" / "mc4" / "summary.json").is_file()
    # a report elsewhere: the previous report folder (command "report") is not an output folder
    code, out, _ = run_his("report", tree, "--out", tree.parent / f"{tree.name}-rep")
    assert code == 0 and "5 output folder(s)" in out
    md2 = (tree.parent / f"{tree.name}-rep" / "report.md").read_text()
    for link in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md2):
        assert (tree.parent / f"{tree.name}-rep" / unquote(link)).is_file()


def test_report_default_is_a_fresh_folder(run_his, tree, tmp_path, monkeypatch):
    """Without --out each report goes to a new runs/report-<name>-<time>[-n], never onto an earlier one."""
    monkeypatch.chdir(tmp_path)
    outs = []
    for _ in range(2):
        code, out, err = run_his("report", tree)
        assert code == 0, err
        outs.append(out.splitlines()[0].rsplit("-> ", 1)[1])
    assert outs[0] != outs[1] and all(o.startswith(f"runs/report-{tree.name}-") for o in outs)
    assert all((tmp_path / o / "report.html").is_file() for o in outs)


def test_bad_results_dirs_exit_2_with_one_line(run_his, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for path, expect in ((tmp_path / "nope", "no such folder"), (tmp_path, "no summary.json")):
        code, _, err = run_his("report", path)
        assert code == 2 and expect in err and str(path) in err, err
        assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    (tmp_path / "a.txt").write_text("x")
    code, _, err = run_his("report", tmp_path / "a.txt")
    assert code == 2 and "not a folder" in err
    bad = tmp_path / "r" / "predict" / "x"
    bad.mkdir(parents=True)
    (bad / "summary.json").write_text('{"command": "predict", ')
    code, _, err = run_his("report", tmp_path / "r")
    assert code == 2 and str(bad / "summary.json") in err and "corrupt" in err
    assert len(err.strip().splitlines()) == 1
    (bad / "summary.json").write_text("[1, 2]")
    code, _, err = run_his("report", tmp_path / "r")
    assert code == 2 and "JSON object" in err
    assert not (tmp_path / "r" / "report").exists() and not (tmp_path / "runs").exists()


def test_library_reads_summaries_defensively(tmp_path):
    f = tmp_path / "predict" / "odd"
    f.mkdir(parents=True)
    # stable keys of the wrong types must not break the page
    (f / "summary.json").write_text(json.dumps({"command": "predict", "setup": [1], "modes": {"x": 1},
                                                "setups": "none", "provenance": None}))
    g = tmp_path / "fit-forced" / "odd"
    g.mkdir(parents=True)
    (g / "summary.json").write_text(json.dumps({"command": "fit-forced", "theory2": {"k_v": "big"},
                                                "recordings": [None, 3]}))
    folders = find_output_folders(tmp_path)
    assert [x.rel for x in folders] == ["predict/odd", "fit-forced/odd"]
    html_text, md = build_report(tmp_path, generated="2000-01-01T00:00:00+00:00")
    assert "2000-01-01" in html_text and "predict/odd" in md
    assert "No provenance recorded" in html_text


def test_pipe_table_converter():
    out = pipe_table_to_html("| a | b |\n|:---|---:|\n| x \\| y | 2 |")
    assert "<th" in out and "x | y" in out and 'text-align:right' in out
    assert pipe_table_to_html("no table here") is None


def _diag_summary(**kw) -> dict:
    s = {"command": "diagnose", "outcome": "named", "named_effects": ["top_mount_compliance"],
         "effects": {"top_mount_compliance": {"stiffness": 5.9e6}}, "k_v": 2.66e9,
         "candidates": [
             {"name": "top_mount_compliance", "params": {"stiffness": 5.9e6},
              "fit_params": {"compliance": 1.69e-7},
              "stderr": {"top_mount_compliance.compliance": 4.4e-10}, "epsilon": 2.3e-6, "delta_aicc": -1.4e5,
              "accepted": True, "reasons": [], "step": 1},
             {"name": "fluid_compliance", "params": {"bulk_modulus": 2.3e9}, "epsilon": 1.8e-4,
              "delta_aicc": -3.1e4, "accepted": True, "reasons": [], "step": 1},
             {"name": "gas_polytropic", "params": {}, "epsilon": None, "delta_aicc": 0.0, "accepted": False,
              "reasons": ["not shortlisted"], "step": 1}],
         "epsilon_before": 2.76e-4, "epsilon_after": 2.27e-6, "epsilon_noise": 2.85e-6}
    s.update(kw)
    return s


def test_diagnosis_view_words_units_and_reasons(tmp_path):
    from hiscli.diagnosis.results import DiagnosisResult
    from hiscli.report.findings import folder_view
    from hiscli.report.gather import OutputFolder

    def diag(**kw) -> DiagnosisResult:
        return DiagnosisResult.model_validate(_diag_summary(**kw))

    one_sweep = [{"file": "a.h5", "setup": "anti-oppositional, 20 bar", "split": "train"}]
    v = folder_view(OutputFolder(tmp_path, "diagnose/x", diag(splits=one_sweep)))
    words = " ".join([v.verdict] + [f"{k} {x}" for k, x in v.key]
                     + [" ".join(r) for t in v.tables for r in t.rows])
    assert "held-out" not in words and "held out" in words  # "none held out", said once
    assert "stiffness 5.9 × 10⁶ N/m" in v.verdict and "compliance 1.69 × 10⁻⁷ m/N ± 0.26 %" in v.verdict
    assert "276 × 10⁻⁶ → 2.27 × 10⁻⁶" in v.verdict  # ε at one scale
    table = v.tables[0]
    why = {r[1]: r[-1] for r in table.rows}
    assert why["top_mount_compliance"] == "named" and why["gas_polytropic"] == "not shortlisted"
    assert "top_mount_compliance explained the data better" in why["fluid_compliance"]  # accepted, not named
    assert not {"lm_score", "lrt", "delta_aicc", "chi2_test_red"} & set(table.columns)
    assert "ΔAICc" in table.legend and "LM score" in table.legend
    held = [{"file": "a.h5", "setup": "s", "split": "train"}, {"file": "b.h5", "setup": "t", "split": "test"}]
    v = folder_view(OutputFolder(tmp_path, "diagnose/x", diag(splits=held)))
    assert "held-out" in v.verdict
    # partial: what was named, and where the remaining gap sits
    rem = [{"setup": "anti-synchronous, 25 bar", "channel": "roll", "band": "8-15 Hz", "reduced_chi2": 42.0}]
    v = folder_view(OutputFolder(tmp_path, "diagnose/x", diag(outcome="partial", remainder=rem)))
    assert v.tone == "warn" and "a gap remains" in v.verdict
    assert ("remaining gap", "anti-synchronous, 25 bar, roll, 8-15 Hz: reduced χ² 42") in v.key


def test_two_faults_of_one_kind_each_show_their_own_values(tmp_path):
    """Two gains named (the second keyed `sensor_gain:wheel_right`): the verdict gives each its channel and
    gain, not the first one's twice."""
    from hiscli.diagnosis.results import DiagnosisResult
    from hiscli.report.findings import folder_view
    from hiscli.report.gather import OutputFolder

    s = DiagnosisResult.model_validate(_diag_summary(
        named_effects=["sensor_gain", "sensor_gain"], named_keys=["sensor_gain:wheel_left",
                                                                  "sensor_gain:wheel_right"],
        effects={"sensor_gain": {"channel": "wheel_left", "gain": 1.03},
                 "sensor_gain:wheel_right": {"channel": "wheel_right", "gain": 0.96}}, candidates=[]))
    v = folder_view(OutputFolder(tmp_path, "diagnose/x", s))
    assert "wheel_left" in v.verdict and "wheel_right" in v.verdict
    assert "0.96" in v.verdict and "1.03" in v.verdict


def test_figures_are_recompressed_not_redrawn(tmp_path):
    from hiscli.report.images import compress_png

    fig, ax = plt.subplots(figsize=(6, 7.5), dpi=200)
    ax.plot([0, 1, 2], [1, 0, 1], color="C1", ls="--")
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    small = compress_png(buf.getvalue())
    assert small.startswith(PNG) and len(small) < len(buf.getvalue()) / 2
    big, out = mpimg.imread(io.BytesIO(buf.getvalue())), mpimg.imread(io.BytesIO(small))
    assert out.shape[1] == 720 and abs(out.shape[0] / out.shape[1] - big.shape[0] / big.shape[1]) < 0.01
    # the orange dashed line survives the palette: some pixel is still clearly orange
    rgb = out[..., :3]
    assert ((rgb[..., 0] > 0.9) & (rgb[..., 2] < 0.3) & (rgb[..., 1] > 0.4)).any()


# keys of specs/cli-contract.md's summary.json that only the result models may name as keys (theory1 and
# theory2 also name a Theory2Fit's model curves; k_v_cyl, modes, omega_n_rad_s are parameter and column names)
CONTRACT_KEYS = ("named_effects", "epsilon_before", "epsilon_after", "config_out", "remainder", "k_v_ci95",
                 "mean_pressures_Pa", "free_fit", "outcome", "candidates", "recordings", "setups",
                 "calibration", "provenance", "measured_modes", "reduced_chi2_test_before")


def test_rendering_holds_no_summary_keys():
    """The report reads summary.json through the typed results only: gathering, the command -> model map,
    the findings and the renderer name no key (no subscript, no .get of a literal, no quoted key)."""
    import re as _re

    pkg = Path(__file__).resolve().parents[1] / "hiscli" / "report"
    for name in ("html.py", "findings.py", "summaries.py", "gather.py"):
        src = (pkg / name).read_text(encoding="utf-8")
        assert not _re.search(r"summary\s*\[|summary\.get\(|\bs\.get\(|\.get\([\"'][a-z_]+[\"']", src), name
        assert not _re.search(r"json\.loads?\(", src), name
        for key in ("named_effects", "epsilon_before", "k_v_ci95", "theory2", "mean_pressures_Pa",
                    "provenance"):
            assert f'"{key}"' not in src and f"'{key}'" not in src, (name, key)


def test_no_module_outside_cli_builds_or_parses_a_summary_dict():
    """Acceptance 1 of issue 14: outside hiscli/cli/ and the result models (`results.py`), no module
    subscripts a summary, json-loads a summary.json or writes a contract key as a dict key or subscript."""
    import re as _re

    pkg = Path(__file__).resolve().parents[1] / "hiscli"
    keys = "|".join(CONTRACT_KEYS)
    keyed = _re.compile(rf"""(\[\s*|\.get\(\s*|\.pop\(\s*)["']({keys})["']|["']({keys})["']\s*:""")
    offences = []
    for p in sorted(pkg.rglob("*.py")):
        rel = p.relative_to(pkg).as_posix()
        if rel.startswith("cli/") or p.name == "results.py":
            continue
        src = p.read_text(encoding="utf-8")
        if _re.search(r"summary\s*\[|summary\.get\(", src):
            offences.append((rel, "subscripts a summary"))
        if _re.search(r"json\.loads?\(", src) and "summary.json" in src:
            offences.append((rel, "json-loads a summary.json"))
        offences += [(rel, f"line {src.count(chr(10), 0, m.start()) + 1}: {m[0]}")
                     for m in keyed.finditer(src)]
    assert not offences, offences
    # the check can fail: a summary dict written the old way is caught
    assert keyed.search('summary = {"outcome": out["outcome"]}')


FIXTURES = Path(__file__).resolve().parent / "fixtures" / "previous-summaries"


class _Text(HTMLParser):
    """The page's text, one chunk a line, without the style sheet."""

    def __init__(self):
        super().__init__()
        self.out, self.skip = [], False

    def handle_starttag(self, tag, attrs):
        self.skip = tag == "style"

    def handle_endtag(self, tag):
        self.skip = False

    def handle_data(self, data):
        if data.strip() and not self.skip:
            self.out.append(" ".join(data.split()))


def test_summaries_of_the_previous_version_give_the_same_page(tmp_path):
    """summary.json files written by the previous hiscli (predict of two configs, fit-free on the paper's
    table with a calibration and on rig decays, a joint fit-forced, a named and a one-sweep diagnosis) load
    through the typed results, and the page says what the previous report said (report-text.txt, made by
    the previous version from these files): headline, verdicts, key numbers, tables, provenance."""
    import shutil

    from hiscli import __version__
    from hiscli.report.summaries import load_result

    root = tmp_path / "results"
    shutil.copytree(FIXTURES, root)
    for p in root.rglob("summary.json"):
        assert type(load_result(p)).__name__.endswith("Result") and load_result(p).command != "?"
    html_text, _ = build_report(root, root / "report", title="previous summaries",
                                generated="2000-01-01T00:00:00+00:00")
    page = _Text()
    page.feed(html_text)
    got = ("\n".join(page.out).replace(f"by hiscli {__version__} from", "by hiscli VERSION from")
           .replace(str(root), "RESULTS") + "\n")
    expected = (FIXTURES / "report-text.txt").read_text(encoding="utf-8")
    # the one change: an instrument candidate's channel (a string) is shown; the previous reader dropped it
    assert "channel sprung_left, gain 0.995" in got
    assert re.sub(r"channel (sprung|wheel)_\w+", "channel –", got) == expected
    assert "k_v = 2.643 × 10⁹ kg s⁻¹ m⁻⁴ (95 % interval 2.634–2.652 × 10⁹)" in got


def test_an_intervals_ends_are_told_apart():
    """k_v and its 95 % interval get the digits that separate the ends (a full car's narrow interval)."""
    from hiscli.report.findings import apart, kv9

    assert apart(2.622e9, 2.640e9) == 4
    assert apart(2.99970e9, 2.99990e9) == 5 and kv9(2.99970e9, 5) != kv9(2.99990e9, 5)
    assert apart(3e9, 3e9) == 8  # ends alike at every precision: the most digits


def test_a_value_within_its_error_of_zero_has_its_error_absolute_not_in_per_cent():
    """A thermal rate at its limit 0 (adiabatic), 1.66e-14 ± 0.9 1/s, was printed "± 5.4e+13 %"; a value
    larger than its error keeps the per cent (the committed gas campaign's n 1.35 ± 0.034 %)."""
    from hiscli.report.findings import _value_pm

    assert _value_pm("thermal_rate", 1.66e-14, 0.9, "1/s") == "thermal_rate 1.66 × 10⁻¹⁴ 1/s ± 0.9 1/s"
    assert _value_pm("n", 1.35, 4.6e-4, "") == f"n 1.35 ± {100 * 4.6e-4 / 1.35:.2g} %" == "n 1.35 ± 0.034 %"
    assert _value_pm("damping", 208.4, 280.0, "N s/m").endswith("± 280 N s/m")
