"""Fault injection (issue 13, 27): damaged run folders given to the report, `vvroll plot` and the Python API;
bad input to plot and the API. Truth plant and short runs only."""

import time

import pytest

from faults_common import one_line_error, short_run
from harness import scenario as scen
from harness.cli import main
from harness.run import run_scenario



# ---- reports from damaged folders ------------------------------------------------------------------

@pytest.fixture(scope="module")
def good_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("good")
    run_scenario(short_run(duration_s=0.3), "truth", out)
    return out


DAMAGE = {
    "truncated_run_json": ("run.json", lambda b: b[:100], "run.json is not valid JSON"),
    "foreign_run_json": ("run.json", lambda b: b'{"hello": 1}', "not a vvroll run.json"),
    "list_run_json": ("run.json", lambda b: b"[1, 2]", "not a JSON object"),
    "binary_run_json": ("run.json", lambda b: b"\xff\xfe\x00\x01", "run.json is not UTF-8"),
    "binary_history": ("history.csv", lambda b: b"\xff\xfe\x00\x01" * 50, "history.csv is not UTF-8"),
    "foreign_history": ("history.csv", lambda b: b"a,b\n1,2\n", "lacks column 't_s'"),
    "text_in_history": ("history.csv", lambda b: b.replace(b"\n0.01,", b"\nzero,", 1), "is not numeric"),
    "ragged_history": ("history.csv", lambda b: b + b"1,2,3,4,5,6,7,8,9,10" * 20 + b"\n", "not a readable CSV"),
    "corrupt_metrics": ("metrics.json", lambda b: b[: len(b) // 2], "metrics.json is not valid JSON"),
    "foreign_metrics": ("metrics.json", lambda b: b'{"claims": [1]}', "not a vvroll metrics.json"),
    "corrupt_modes": ("modes.csv", lambda b: b"\x00\x01\x02\xff" * 10, "modes.csv is not UTF-8"),
}


def _damaged(good_run, tmp_path, case):
    import shutil
    fname, damage, _ = DAMAGE[case]
    folder = tmp_path / case
    shutil.copytree(good_run, folder)
    (folder / fname).write_bytes(damage((folder / fname).read_bytes()))
    return folder


@pytest.mark.parametrize("case", sorted(DAMAGE))
def test_load_run_refuses_a_damaged_folder_naming_file_and_reason(case, good_run, tmp_path):
    from reports.build import ReportInputError, load_run
    folder = _damaged(good_run, tmp_path, case)
    with pytest.raises(ReportInputError, match=DAMAGE[case][2]) as exc:
        load_run(folder)
    assert str(folder) in str(exc.value)


def test_report_builds_from_the_good_folders_and_names_the_damaged(good_run, tmp_path, capsys):
    bad = [_damaged(good_run, tmp_path, case) for case in ("truncated_run_json", "binary_history", "corrupt_modes")]
    rc = main(["report", str(good_run), *map(str, bad), "--out", str(tmp_path / "report")])
    captured = capsys.readouterr()
    assert rc == 2
    assert all(f"refused {b}" in captured.err for b in bad) and "Traceback" not in captured.err
    assert "(from 1 of 4 folders)" in captured.out
    assert (tmp_path / "report" / "report.html").exists() and (tmp_path / "report" / "report.pdf").exists()
    assert not list((tmp_path / "report").glob(".report-*"))  # the temporary folder is gone


# ---- plot and the Python API on bad input (issue 27) ---------------------------------------------------------

@pytest.mark.parametrize("case", sorted(DAMAGE))
def test_plot_refuses_a_damaged_folder_as_the_report_does(case, good_run, tmp_path, capsys):
    folder = _damaged(good_run, tmp_path, case)
    assert main(["plot", str(folder), "--out", str(tmp_path / "p.png")]) == 2
    err = capsys.readouterr().err
    one_line_error(err)
    assert DAMAGE[case][2] in err and str(folder) in err
    assert not (tmp_path / "p.png").exists()


@pytest.mark.parametrize("argv,expect", [
    (["--out", "x.xyz"], "unknown image format '.xyz'; expected one of"), (["--out", "plot"], "no image format suffix"),
    (["--signals", ",".join(["phi"] * 1000)], "1,000 signals; at most 16 panels"),
    (["--signals", "phi,nope"], "unknown signal 'nope'"),
    (["--signals", ""], "expected at least one signal name"), (["--signals", " , "], "expected at least one signal name"),
    (["--signals", "phi,,p"], "an empty name in 'phi,,p'")])
def test_plot_refuses_bad_flags_at_once(argv, expect, good_run, tmp_path, capsys):
    argv = [a if a not in ("x.xyz", "plot") else str(tmp_path / a) for a in argv]
    t0 = time.monotonic()
    assert main(["plot", str(good_run), *argv] + ([] if "--out" in argv else ["--out", str(tmp_path / "p.png")])) == 2
    err = capsys.readouterr().err
    one_line_error(err)
    assert expect in err and time.monotonic() - t0 < 30
    assert not list(tmp_path.glob("*.png")) and not list(tmp_path.glob(".*.tmp"))


def test_plot_writes_whole_and_replaces_a_link(good_run, tmp_path):
    victim = tmp_path / "victim.png"
    victim.write_bytes(b"precious")
    (tmp_path / "p.png").symlink_to(victim)
    assert main(["plot", str(good_run), "--signals", "phi,p", "--out", str(tmp_path / "p.png")]) == 0
    assert victim.read_bytes() == b"precious" and not (tmp_path / "p.png").is_symlink()
    assert (tmp_path / "p.png").read_bytes()[:4] == b"\x89PNG" and not list(tmp_path.glob(".*.tmp"))


@pytest.mark.parametrize("call,expect", [
    (lambda fly: fly("alpha-pulse", failures=3), "failures: expected a list of"),
    (lambda fly: fly("alpha-pulse", failures=[3]), "failures[0]: expected a string"),
    (lambda fly: fly("alpha-pulse", failure=3), "failure: expected a string"),
    (lambda fly: fly("alpha-pulse", mach="0.6"), "mach: expected a number, got str '0.6'"),
    (lambda fly: fly("alpha-pulse", mach=True), "mach: expected a number, got bool True"),
    (lambda fly: fly("alpha-pulse", seed=1.5), "seed: expected a whole number"),
    (lambda fly: fly("alpha-pulse", limiter="no"), "limiter: expected True or False, got str 'no'"),
    (lambda fly: fly("alpha-pulse", criteria=[1]), "criteria: expected a dict"),
    (lambda fly: fly("alpha-pulse", label=7), "label: expected a non-empty string"),
    (lambda fly: fly("alpha-pulse", plant=3), "plant: expected a string"),
    (lambda fly: fly("alpha-pulse", out=3), "out: expected a folder path"),
    (lambda fly: fly("alpha-pulse", force="yes"), "force: expected True or False"),
    (lambda fly: fly(42), "scenario_or_path: expected a built-in scenario name"),
])
def test_the_api_refuses_wrong_types_naming_the_type_expected(call, expect):
    from harness import api
    with pytest.raises(api.ArgumentError) as exc:
        call(api.fly)
    assert expect in str(exc.value) and isinstance(exc.value, (TypeError, scen.ScenarioError))


def test_the_api_refuses_what_the_cli_refuses(capsys):
    from harness import api
    with pytest.raises(scen.ScenarioError, match="bank_deg and load_factor_g: give one of them"):
        api.fly("alpha-pulse", bank_deg=60.0, load_factor_g=2.0, duration_s=0.1)
    assert main(["trim", "--bank-deg", "60", "--load-factor", "2"]) == 2
    base = scen.resolve("alpha-pulse")
    for text in ("never:5", "delayed", "delayed:-1", "switch:"):  # what --failure-knowledge refuses
        with pytest.raises(scen.ScenarioError, match="expected switch, never, identified or delayed:SECONDS"):
            api.with_overrides(base, failure_knowledge=text)
        assert main(["fly", "alpha-pulse", "--failure-knowledge", text]) == 2
    with pytest.raises(scen.ScenarioError, match="label: expected a non-empty label"):
        api.with_overrides(base, label="  ")
    assert main(["fly", "alpha-pulse", "--label", "  "]) == 2
    capsys.readouterr()
    # a label is printed on terminals and in reports: no control character (an escape sequence recoloured the
    # terminal), at most 200 characters typed, as a name; the same in a scenario file's label
    for label, expect in (("a\x1b[31mred", r"contains the control character '\\x1b'"), ("a\nb", "control character"),
                          ("x" * 201, "201 characters; at most 200")):
        with pytest.raises(scen.ScenarioError, match=expect):
            api.with_overrides(base, label=label)
        assert main(["fly", "alpha-pulse", "--label", label]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error: --label: "), err
    with pytest.raises(scen.ScenarioError, match=r"label: contains the control character '\\x07'"):
        scen.from_dict({**scen.to_raw(base), "label": "bell\x07"}, "f.toml")
    assert api.with_overrides(base, label="x" * 200).label == "x" * 200
    with pytest.raises(api.ArgumentError, match="path: expected a folder path"):
        api.load_run(3)


def test_every_api_override_has_its_type_check():
    """An override added to harness.api.OVERRIDES gets its accepted types in _TYPES (the type check
    would otherwise miss it)."""
    from harness import api
    assert set(api._TYPES) == set(api.OVERRIDES)


@pytest.mark.parametrize("case", sorted(DAMAGE))
def test_the_api_load_run_refuses_a_damaged_folder_naming_file_and_reason(case, good_run, tmp_path):
    """harness.load_run reads through harness.reader, which raises the project's RunFolderError (one line,
    the file and what is wrong) as the report's reader refuses the same folders."""
    from harness import api
    from harness.reader import RunFolderError
    folder = _damaged(good_run, tmp_path, case)
    with pytest.raises(RunFolderError, match=DAMAGE[case][2]) as exc:
        api.load_run(folder)
    assert str(folder) in str(exc.value) and "\n" not in str(exc.value)


def test_the_api_load_run_of_a_folder_without_run_json(tmp_path):
    from harness import api
    from harness.reader import NotARunFolder
    with pytest.raises(NotARunFolder, match="not a run folder"):
        api.load_run(tmp_path)
    with pytest.raises(FileNotFoundError):  # as before
        api.load_run(tmp_path)
