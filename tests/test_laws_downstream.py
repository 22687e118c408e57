"""A user's law (examples/roll_pi_law.py, loaded as python:roll_pi_law:RollRatePI from beside its
scenario file) runs everywhere the paper's law does (issue 22): ``vvroll fly``, ``vvroll report``
(beside the paper's law: the scenario's comparison), a campaign (and its report), and the pytest
plugin; a law that crashes ends its item, row or run as error saying so, its rows kept."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pandas as pd

from harness.cli import main

ROOT = Path(__file__).resolve().parents[1]
LAW = "python:roll_pi_law:RollRatePI"


def _suite(folder: Path, duration_s: float = 1.5) -> Path:
    """folder/roll_pi_law.py and folder/test_pi.toml: the example's roll, shortened."""
    folder.mkdir(parents=True, exist_ok=True)
    shutil.copy(ROOT / "examples" / "roll_pi_law.py", folder / "roll_pi_law.py")
    text = (ROOT / "examples" / "roll-pi-law.toml").read_text().replace("duration_s = 5.0", f"duration_s = {duration_s}")
    assert f'law = "{LAW}"' in text
    (folder / "test_pi.toml").write_text(text)
    return folder / "test_pi.toml"


def test_user_law_through_fly_and_the_report_beside_the_papers_law(tmp_path, monkeypatch):
    scen = _suite(tmp_path / "suite")
    monkeypatch.chdir(tmp_path)  # not the law's folder: found beside the scenario file
    assert main(["fly", str(scen), "--plant", "truth", "--out", "pi"]) == 0
    assert main(["fly", str(scen), "--plant", "truth", "--law", "rh-lq", "--out", "paper"]) == 0
    pi = json.loads((tmp_path / "pi" / "truth" / "run.json").read_text())
    assert pi["status"] == "completed" and pi["law"]["class"] == "roll_pi_law.RollRatePI"
    assert json.loads((tmp_path / "paper" / "truth" / "run.json").read_text())["label"] == "roll-pi-law+law=rh-lq"
    assert main(["report", "pi/truth", "paper/truth", "--out", "rep"]) == 0
    html = (tmp_path / "rep" / "report.html").read_text()
    assert "Comparison of the runs" in html and "roll-pi-law+law=rh-lq" in html
    assert "offers no frozen-time analysis" in html  # the user law's NOT EVALUATED, said in the report
    assert "Difference table against the baseline roll-pi-law" in html


def test_user_law_in_a_campaign_and_its_report(tmp_path, monkeypatch):
    _suite(tmp_path / "suite")
    (tmp_path / "suite" / "gains.toml").write_text(
        'name = "pi-gains"\nbase = "test_pi.toml"\nplants = ["truth"]\n'
        '[grid]\n"controller.params.kp_roll_1_s" = [3.0, 5.0]\n')
    monkeypatch.chdir(tmp_path)
    assert main(["campaign", "suite/gains.toml", "--out", "camp", "--workers", "1"]) in (0, 1)
    rows = pd.read_parquet(tmp_path / "camp" / "rows.parquet")
    assert list(rows["status"]) == ["completed", "completed"], rows["status"].tolist()
    assert main(["report", "camp", "--out", "camp-rep"]) == 0
    assert (tmp_path / "camp-rep" / "report.html").is_file()  # the campaign report


def test_a_campaign_refuses_a_law_that_cannot_be_built_before_flying(tmp_path, capsys):
    _suite(tmp_path)
    (tmp_path / "bad.toml").write_text('name = "bad"\nbase = "test_pi.toml"\nplants = ["truth"]\n'
                                       '[grid]\n"controller.params.kp_roll_1_s" = [3.0, -1.0]\n')
    assert main(["campaign", str(tmp_path / "bad.toml"), "--out", str(tmp_path / "camp")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.toml: grid: row 1 (controller.params.kp_roll_1_s=-1) is not a valid scenario: " \
        "controller.params: python:roll_pi_law:RollRatePI refused them: kp_roll_1_s must be a finite number >= 0" \
        in err[0], err
    assert not (tmp_path / "camp").exists()


CRASHING = """
class Crashes:
    def __init__(self, context):
        pass
    def reset(self, trim, pilot):
        self.u = tuple(trim.surfaces_rad)
    def notify_failure(self, t_s, damage):
        raise RuntimeError("no failure handling")
    def step(self, measured, pilot):
        return self.u
"""


def test_user_law_through_the_pytest_plugin(pytester):
    _suite(pytester.path)
    text = (pytester.path / "test_pi.toml").read_text() + "gate = false\n"  # [criteria] is last: judged, not gating
    (pytester.path / "test_pi.toml").write_text(text)
    (pytester.path / "crashes.py").write_text(CRASHING)
    (pytester.path / "test_crash.toml").write_text(
        text.replace('name = "roll-pi-law"', 'name = "crash"').replace(LAW, "python:crashes:Crashes")
        .split("[controller.params]")[0] + "[criteria]\ngate = false\n")
    result = pytester.runpytest_subprocess("--vvroll-plant", "truth", "--vvroll-out", "runs", "-p", "no:cacheprovider")
    result.assert_outcomes(passed=1, failed=1)
    out = result.stdout.str()
    assert "run error: crashed at t=1.00 s: RuntimeError: no failure handling (in law python:crashes:Crashes, " \
           "notify_failure())" in out
    info = json.loads((pytester.path / "runs" / "test_crash" / "truth" / "run.json").read_text())
    assert info["status"] == "error"
    assert len((pytester.path / "runs" / "test_crash" / "truth" / "history.csv").read_text().splitlines()) == 101
