"""Harness: the paper's scenarios on both plants as claims, bad input, determinism, CLI, report."""

import dataclasses
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from harness import metrics, scenario
from harness.cli import main
from harness.cli.validate import without_limiter
from harness.run import run_scenario

_RUNS = {}


def _run(name, plant, tmp_path_factory):
    key = (name, plant)
    if key not in _RUNS:
        out = tmp_path_factory.mktemp(f"{name}-{plant}")
        _RUNS[key] = run_scenario(scenario.resolve(name), plant, out)
    return _RUNS[key]


# JSBSim runs and the browser are marked slow: `pytest -m "not slow"` is the quick loop.
# The paper's own scenarios are tests/scenarios/*.toml, flown through the pytest plugin (every gating
# verdict, their claims included); here the beyond-the-paper run whose claims do not gate but must pass.
SLOW_PLANTS = {"jsbsim"}
CASES = [pytest.param(name, plant, c.claim_id, marks=[pytest.mark.slow] if plant in SLOW_PLANTS else [])
         for name, cs in [("vv-roll-rudder-failure-unknown", "roll")]  # beyond the paper: the controller is never told
         for plant in ("truth", "jsbsim") for c in metrics.CLAIMS[cs]]


@pytest.mark.parametrize("name,plant,claim_id", CASES)
def test_paper_claim(name, plant, claim_id, tmp_path_factory):
    result = _run(name, plant, tmp_path_factory)
    assert result.status == "completed", result.message
    claim = next(c for c in result.claims if c.claim_id == claim_id)
    assert claim.passed, f"{claim.description}: {claim.value:.4f} {claim.unit}, needs {claim.op} {claim.threshold}"


@pytest.mark.parametrize("plant", ["truth", pytest.param("jsbsim", marks=pytest.mark.slow)])
def test_limiter_matters(plant, tmp_path):
    s = without_limiter(scenario.resolve("vv-roll-rudder-failure"))
    result = run_scenario(s, plant, tmp_path)
    assert result.status == "completed", result.message
    judged = metrics.LIMITER_MATTERS.judge(metrics.read_history(tmp_path))
    assert judged.passed, f"without the limiter the peak rate is only {judged.value:.3f} rad/s"


def test_same_scenario_byte_identical_history(tmp_path):
    s = scenario.resolve("vv-roll-rudder-failure")
    a = run_scenario(s, "truth", tmp_path / "a")
    b = run_scenario(s, "truth", tmp_path / "b")
    assert (tmp_path / "a" / "history.csv").read_bytes() == (tmp_path / "b" / "history.csv").read_bytes()
    assert a.status == b.status == "completed"


BAD_FILES = {
    "unknown_key.toml": ('name = "x"\nduration_s = 2.0\ncolour = "red"\n', "colour"),
    "wrong_type.toml": ('name = "x"\nduration_s = "long"\n', "duration_s: expected a number"),
    "missing.toml": ('name = "x"\n', "duration_s: missing"),
    "mach3.toml": ('name = "x"\nduration_s = 2.0\n[condition]\nmach = 3.0\n', "Mach 3.0"),
    "bank120.toml": ('name = "x"\nduration_s = 2.0\n[condition]\nbank_deg = 120.0\n', "bank angle 120"),
    "negative.toml": ('name = "x"\nduration_s = -1.0\n', "duration_s: must be in"),
    "bad_group.toml": ('name = "x"\nduration_s = 2.0\ngroup = "mine"\n', "group: expected one of paper"),
    "late_failure.toml": ('name = "x"\nduration_s = 2.0\n[[failures]]\nsurface = "rudder"\nfraction = 0.5\nt_s = 3.0\n',
                          "failures[0].t_s"),
    "bad_kind.toml": ('name = "x"\nduration_s = 2.0\n[commands]\nalpha_deg = [{kind = "sine"}]\n', "kind"),
    "too_big.toml": ('name = "x"\nduration_s = 2.0\n[commands]\nalpha_deg = [{kind = "step", amplitude = 40.0, '
                     'start_s = 0.0}]\n', "envelope"),
    "not_toml.toml": ('name = "x\n', "not valid TOML"),
    "bad_surface.toml": ('name = "x"\nduration_s = 2.0\n[[failures]]\nsurface = "canard"\nfraction = 0.5\nt_s = 1.0\n',
                         "surface"),
}


@pytest.mark.parametrize("fname", sorted(BAD_FILES))
def test_bad_scenario_file_rejected_with_file_and_key(fname, tmp_path, capsys):
    text, expect = BAD_FILES[fname]
    path = tmp_path / fname
    path.write_text(text)
    with pytest.raises(scenario.ScenarioError, match=re.escape(expect)):
        scenario.load(path)
    rc = main(["fly", str(path), "--plant", "truth", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == 2
    assert str(path) in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()  # rejected before anything runs


@pytest.mark.parametrize("argv", [["fly", "no-such-scenario"], ["fly", "alpha-pulse", "--plant", "moon"],
                                  ["fly", "alpha-pulse", "--failure", "rudder:0.5"],
                                  ["fly", "alpha-pulse", "--mach", "3"], ["trim", "--bank-deg", "95"],
                                  ["derivatives", "--rudder-area-fraction", "2"], ["frobnicate"]])
def test_bad_flags_exit_2_one_line(argv, capsys):
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 2
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_custom_scenario_file_flies(tmp_path, capsys):
    path = tmp_path / "doublet.toml"
    path.write_text('name = "my-doublet"\nduration_s = 1.0\nplants = ["truth"]\n[commands]\n'
                    'roll_rate_rad_s = [{kind = "doublet", amplitude = 0.5, start_s = 0.1, duration_s = 0.6}]\n')
    rc = main(["fly", str(path), "--out", str(tmp_path / "out"), "--failure", "rudder=0.5@0.5"])
    assert rc == 0
    assert (tmp_path / "out" / "truth" / "history.csv").exists()
    hist = metrics.read_history(tmp_path / "out" / "truth")
    assert hist.failure_active.iloc[-1] == 1 and hist.failure_active.iloc[0] == 0


def test_strict_exits_1_on_failed_claim(tmp_path):
    # without the limiter the aileron rate passes 1 rad/s at the roll-in: the Fig. 6 claim fails
    rc = main(["fly", "vv-roll-rudder-failure", "--plant", "truth", "--out", str(tmp_path), "--strict",
               "--no-limiter", "--duration", "1.3"])
    assert rc == 1
    assert main(["fly", "vv-roll-rudder-failure", "--plant", "truth", "--out", str(tmp_path / "b"),
                 "--no-limiter", "--duration", "1.3"]) == 0
    # a claim whose window the 1.3-s run never reaches is not evaluated, rather than failed on NaN
    judged = {c["claim_id"]: c for c in json.loads((tmp_path / "truth" / "metrics.json").read_text())["claims"]}
    assert judged["q_returns_to_trim"]["verdict"] == metrics.NOT_EVALUATED
    assert judged["p_tracking_rms_before_failure"]["verdict"] == "PASS"
    assert judged["surface_rates_limited"]["verdict"] == "FAIL"


def _report_run_dirs(tmp_path_factory):
    return [Path(_run(n, p, tmp_path_factory).out_dir) for n in ("vv-roll-rudder-failure", "alpha-pulse")
            for p in ("truth", "jsbsim")]


@pytest.fixture(scope="module")
def built_report(tmp_path_factory):
    from reports.build import build_report
    return build_report(_report_run_dirs(tmp_path_factory), tmp_path_factory.mktemp("report"), generated="TEST")


def test_report_from_real_runs(tmp_path_factory, tmp_path, built_report):
    from pypdf import PdfReader

    from reports.build import build_report
    dirs = _report_run_dirs(tmp_path_factory)
    html, pdf = built_report
    text = html.read_text()
    for name, cs in [("vv-roll-rudder-failure", "roll"), ("alpha-pulse", "alpha_pulse")]:
        for c in metrics.CLAIMS[cs]:
            assert c.claim_id in text
    assert text.count("data:image/png;base64,") >= 8
    assert not re.search(r'(src|href)="(http|//)', text)
    reader = PdfReader(str(pdf))
    assert len(reader.pages) >= 8
    assert "vvroll validation report" in reader.pages[0].extract_text()
    pdf_text = "\n".join(page.extract_text() for page in reader.pages)
    for section in ("Verdicts", "Flight condition and trim", "Derivative set", "Settings",
                    "Plant agreement", "Controller timing"):
        assert section in pdf_text, section
    # every claim's name (a line may break inside it: after a hyphen, or at a cell's break opportunity)
    unbroken = "".join(pdf_text.replace("\u200b", "").split())
    for name, cs in [("vv-roll-rudder-failure", "roll"), ("alpha-pulse", "alpha_pulse")]:
        for c in metrics.CLAIMS[cs]:
            assert c.claim_id in unbroken, c.claim_id
    again, _ = build_report(dirs, tmp_path / "again", generated="TEST")
    assert again.read_text() == text


CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync"]


@pytest.mark.slow
def test_report_renders_in_headless_chromium(built_report, tmp_path):
    """The HTML report in a real browser: no failed or external loads, no script or console
    errors, every embedded figure decoded, a non-blank full-page screenshot."""
    exe = os.environ.get("VVROLL_CHROMIUM") or shutil.which("chromium") or shutil.which("chromium-browser")
    if not exe:
        pytest.skip("no Chromium on this machine (.ci/run installs Debian's 'chromium'; or set VVROLL_CHROMIUM)")
    from playwright.sync_api import sync_playwright
    html, _ = built_report
    failed, external, errors = [], [], []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=exe, args=CHROMIUM_FLAGS)
        page = browser.new_page(viewport={"width": 1280, "height": 900})
        page.on("requestfailed", lambda r: failed.append(f"{r.url[:80]}: {r.failure}"))
        page.on("request", lambda r: None if r.url.startswith(("file:", "data:")) else external.append(r.url))
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.goto(html.resolve().as_uri(), wait_until="load")
        n_images, n_decoded = page.evaluate(
            "() => [document.images.length, Array.from(document.images).filter(i => i.complete && i.naturalWidth > 0).length]")
        title = page.title()
        shot = tmp_path / "report.png"
        page.screenshot(path=str(shot), full_page=True)
        browser.close()
    assert not failed, failed
    assert not external, external
    assert not errors, errors
    assert n_images >= 8 and n_decoded == n_images, (n_images, n_decoded)
    assert "vvroll" in title
    import matplotlib.image
    pixels = matplotlib.image.imread(shot)
    assert pixels.shape[0] > 2000 and pixels.std() > 0.05  # a long page with content, not blank


def test_fly_failure_knowledge_flag_delays_what_the_controller_learns(tmp_path):
    rc = main(["fly", "vv-roll-rudder-failure", "--plant", "truth", "--out", str(tmp_path), "--duration", "1.5",
               "--failure-knowledge", "delayed:0.3"])
    assert rc == 0
    history = metrics.read_history(tmp_path / "truth")
    assert history.t_s[history.failure_active == 1].min() == pytest.approx(1.0)
    assert history.t_s[history.model_failed == 1].min() == pytest.approx(1.3)
    assert main(["fly", "vv-roll-rudder-failure", "--failure-knowledge", "delayed:soon", "--out", str(tmp_path)]) == 2


def test_a_crash_mid_run_keeps_the_data_and_says_where(tmp_path, monkeypatch):
    import controller.law as law_module
    real_step = law_module.RecedingHorizonController.step

    def failing_step(self, state, pilot):
        if state.t_s >= 0.5 - 1e-9:
            raise np.linalg.LinAlgError("injected")
        return real_step(self, state, pilot)

    monkeypatch.setattr(law_module.RecedingHorizonController, "step", failing_step)
    s = dataclasses.replace(scenario.resolve("alpha-pulse"), duration_s=1.0)
    result = run_scenario(s, "truth", tmp_path / "run")
    assert result.status == "error" and "crashed at t=0.50 s: LinAlgError: injected" in result.message
    history = metrics.read_history(tmp_path / "run")
    assert len(history) == 50 and history.t_s.values[-1] == pytest.approx(0.49)
    info = json.loads((tmp_path / "run" / "run.json").read_text())
    assert info["status"] == "error" and "LinAlgError" in info["traceback"]
    assert json.loads((tmp_path / "run" / "metrics.json").read_text())["status"] == "error"
    assert main(["fly", "alpha-pulse", "--plant", "truth", "--duration", "1.0", "--out", str(tmp_path / "cli")]) == 1
    # the partial run still gets a report that says so plainly
    from reports.build import build_report
    html, pdf = build_report([tmp_path / "run"], tmp_path / "report", generated="TEST")
    text = html.read_text()
    assert "crashed at t=0.50 s" in text and "(error)" in text and pdf.exists()


def test_a_signal_inside_a_compiled_call_is_an_interruption_not_a_crash(tmp_path, monkeypatch):
    """A handled signal raised while a compiled (numba) function returns comes out as "SystemError:
    ... returned a result with an exception set" with the signal as its cause (seen under Ctrl-C in
    validate): the run is "interrupted", as for the signal itself, not "error"."""
    import controller.law as law_module
    from harness import interrupt
    real_step = law_module.RecedingHorizonController.step

    def interrupted_step(self, state, pilot):
        if state.t_s >= 0.3 - 1e-9:
            try:
                raise interrupt.Interrupted("SIGTERM")
            except interrupt.Interrupted as exc:
                raise SystemError("CPUDispatcher(<function sweeps>) returned a result with an exception set") from exc
        return real_step(self, state, pilot)

    monkeypatch.setattr(law_module.RecedingHorizonController, "step", interrupted_step)
    s = dataclasses.replace(scenario.resolve("alpha-pulse"), duration_s=1.0)
    with pytest.raises(KeyboardInterrupt, match=r"^interrupted \(SIGTERM\) at t=0\.30 s$"):
        run_scenario(s, "truth", tmp_path / "run")
    info = json.loads((tmp_path / "run" / "run.json").read_text())
    assert info["status"] == "interrupted" and "traceback" not in info
    assert len(metrics.read_history(tmp_path / "run")) == 30
    assert interrupt.in_chain(ValueError("x")) is None


def test_a_dead_workers_run_is_recorded_as_error(tmp_path):
    from harness.cli.validate import _record_lost_run
    (tmp_path / "run.json").write_text(json.dumps({"status": "running", "plant": "jsbsim"}))
    _record_lost_run(tmp_path, "worker process died (JSBSim abort?)")
    info = json.loads((tmp_path / "run.json").read_text())
    assert info["status"] == "error" and "worker process died" in info["message"]


def test_report_rejects_non_run_folder(tmp_path):
    rc = main(["report", str(tmp_path), "--out", str(tmp_path / "r")])
    assert rc == 2


def test_cli_list_and_trim_json():
    out = subprocess.run([sys.executable, "-m", "harness.cli", "list"], capture_output=True, text=True)
    assert out.returncode == 0 and "vv-roll-rudder-failure" in out.stdout and "beta-pulse" in out.stdout
    out = subprocess.run([sys.executable, "-m", "harness.cli", "trim", "--json"], capture_output=True, text=True)
    import json
    data = json.loads(out.stdout)
    assert abs(data["qbar_psf"] - 499.0) < 1.0


def test_scenario_round_trips_through_raw_dict():
    """to_raw is what overrides and campaigns edit: every field must come back unchanged."""
    for name in scenario.builtin_names():
        s = scenario.resolve(name)
        back = scenario.from_dict(scenario.to_raw(s), s.source)
        assert dataclasses.replace(back, group=s.group) == s, name
