"""`vvroll new FILE.toml` (issue 25): a commented template that loads, kept unless --force, bad input
refused in one line. (The template as written was flown on both plants by hand, `vvroll fly FILE
--strict`: every gating verdict PASS, exit 0; flying it here would make this a slow test.)"""

import os

import pytest

from harness import scenario as scen
from harness.cli import main


def test_new_writes_a_commented_template_that_loads(tmp_path, capsys):
    path = tmp_path / "left-turn-roll.toml"
    assert main(["new", str(path)]) == 0
    text = path.read_text(encoding="utf-8")
    s = scen.load(path)
    assert s.name == "left-turn-roll" and s.group == "custom" and s.condition.bank_deg == 72.0
    assert text.count("\n#") >= 10 and "docs/scenario-format.md" in text  # commented: options and where the keys are
    # every commented-out option loads too once uncommented (the template's own examples are valid)
    import re
    import tomllib
    option = re.compile(r"# (\[\[?[a-z_.]+\]\]?|[a-z_]+ = )")  # a commented-out table or key
    uncommented = "\n".join(line[2:] if option.match(line) else line for line in text.splitlines())
    raw = tomllib.loads(uncommented)
    assert raw["failures"][0]["surface"] == "rudder" and raw["controller"]["law"] == "rh-lq"
    scen.from_dict(raw, "uncommented template")
    assert f"vvroll fly {path} --dry-run" in capsys.readouterr().err


def test_new_refuses_to_overwrite_without_force(tmp_path, capsys):
    path = tmp_path / "m.toml"
    path.write_text("mine")
    assert main(["new", str(path)]) == 2
    err = capsys.readouterr().err
    assert err == f"error: vvroll new: {path}: already exists; use --force to replace it\n"
    assert path.read_text() == "mine"
    assert main(["new", str(path), "--force"]) == 0 and scen.load(path).name == "m"


@pytest.mark.parametrize("name,expect", [("m.txt", "expected a file name ending in .toml"),
                                         ("no-such-dir/m.toml", "no such folder"), ("dir.toml", "is a folder"),
                                         ("link.toml", "is a symbolic link")])
def test_new_bad_input_exits_2_in_one_line(tmp_path, capsys, name, expect):
    (tmp_path / "dir.toml").mkdir()
    os.symlink(tmp_path / "elsewhere.toml", tmp_path / "link.toml")
    assert main(["new", str(tmp_path / name)]) == 2
    err = capsys.readouterr().err
    assert expect in err and err.count("\n") == 1, err
    assert not (tmp_path / "elsewhere.toml").exists()


def test_a_stem_that_is_no_scenario_name_gets_the_default(tmp_path):
    path = tmp_path / "\u0007.toml"  # a control character: not a valid scenario name
    assert main(["new", str(path)]) == 0
    assert scen.load(path).name == "my-maneuver"
