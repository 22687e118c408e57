"""The README and docs/ kept equal to the code: the README's scenario example loads, every link
resolves, the docs index lists every page, and the scenario and campaign file-format pages show every
key their loaders accept (each loader asked, by an unknown key, which keys it takes there)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from harness import scenario as scen

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = ROOT / "docs"


def test_readme_scenario_example_loads(tmp_path):
    block = re.search(r"```toml\n(.*?)```", README.read_text(encoding="utf-8"), re.S).group(1)
    path = tmp_path / "my-left-roll.toml"
    path.write_text(block, encoding="utf-8")
    s = scen.load(path)
    assert s.name == "my-left-roll" and s.condition.bank_deg == -72.0 and len(s.failures) == 1


def test_every_link_resolves():
    for page in [README, *DOCS.glob("*.md")]:
        for target in re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", page.read_text(encoding="utf-8")):
            if "://" in target:
                continue
            assert (page.parent / target).exists(), f"{page.relative_to(ROOT)}: broken link {target}"


def test_docs_index_lists_every_page():
    index = (DOCS / "README.md").read_text(encoding="utf-8")
    for page in DOCS.glob("*.md"):
        if page.name != "README.md":
            assert f"]({page.name})" in index, f"docs/README.md does not list {page.name}"


# ---- the file-format references kept equal to the loaders (issue 25) --------------------------------------

def _indented_blocks(page: Path) -> list[dict]:
    """Each indented (4-space) code block of a Markdown page that parses as TOML, parsed."""
    import tomllib
    blocks, current = [], []
    for line in page.read_text(encoding="utf-8").splitlines() + [""]:
        if line.startswith("    ") or (current and not line.strip()):
            current.append(line[4:])
            continue
        if current:
            try:
                blocks.append(tomllib.loads("\n".join(current)))
            except tomllib.TOMLDecodeError:
                pass
        current = []
    return blocks


def _accepted(load, raw: dict, table: list, error) -> str:
    """What the loader says when an unknown key is put in ``table`` (a path into ``raw``): the text after
    "expected" (the loader's own list of the keys it accepts there)."""
    import copy
    raw = copy.deepcopy(raw)
    t = raw
    for part in table:
        t = t[part] if isinstance(part, int) or part in t else t.setdefault(part, {})
    t["zz_not_a_key"] = 1
    with pytest.raises(error) as exc:
        load(raw)
    message = re.search(r"zz_not_a_key: unknown (?:key|coefficient group); expected (.*)$", str(exc.value))
    assert message, str(exc.value)
    return message.group(1)


def _one_of(text: str) -> set:
    return set(text.removeprefix("one of ").split(", "))


def test_scenario_format_page_shows_every_key_the_loader_accepts():
    doc = {}
    for block in _indented_blocks(DOCS / "scenario-format.md"):
        doc.update(block)
    minimal = {"name": "probe", "duration_s": 1.0, "failures": [{"surface": "rudder", "fraction": 0.5, "t_s": 0.5}],
               "atmosphere": {"gusts": [{"t_s": 0.5, "down_fps": -10.0}]}}
    load = lambda raw: scen.from_dict(raw, "probe")  # noqa: E731
    accepted = lambda *table: _one_of(_accepted(load, minimal, list(table), scen.ScenarioError))  # noqa: E731
    equal = {(): doc, ("condition",): doc["condition"], ("commands",): doc["commands"],
             ("failures", 0): doc["failures"][0], ("controller",): doc["controller"], ("plant",): doc["plant"],
             ("plant", "actuators"): doc["plant"]["actuators"], ("sensors", "q_rad_s"): doc["sensors"]["q_rad_s"],
             ("atmosphere",): doc["atmosphere"], ("atmosphere", "gusts", 0): doc["atmosphere"]["gusts"][0]}
    text = (DOCS / "scenario-format.md").read_text(encoding="utf-8")
    for table, shown in equal.items():  # a key another excludes is named in a comment: "# or load_factor_g = 3.0"
        keys = accepted(*table)
        where = f"docs/scenario-format.md [{'.'.join(map(str, table))}]"
        assert set(shown) <= keys, f"{where}: the loader refuses {sorted(set(shown) - keys)}"
        assert all(f"or {k} = " in text or f"# {k} = " in text for k in keys - set(shown)), \
            f"{where}: not shown {sorted(keys - set(shown))}"
    # open tables (any field of a dataclass, any channel): what the page shows is accepted, and its
    # comments name every choice
    for table, shown in ((("controller", "weights"), doc["controller"]["weights"]),
                         (("plant", "aero_scale"), doc["plant"]["aero_scale"]), (("sensors",), doc["sensors"])):
        keys = accepted(*table)
        assert set(shown) <= keys, table
    for group in accepted("plant", "aero_scale") | (accepted("sensors") - {"delay_steps"}):
        assert re.search(rf"\b{group}\b", text), f"docs/scenario-format.md does not name {group}"
    fixed, limits = _accepted(load, minimal, ["criteria"], scen.ScenarioError).split(" or one of ")
    commented = {k for k in fixed.split(", ") if f"# {k} = " in text}   # a key excluding others: roll_legs
    assert (set(doc["criteria"]) - set(limits.split(", "))) | commented == set(fixed.split(", ")), "[criteria]"


def test_scenario_format_page_example_loads_as_one_file(tmp_path):
    """The page's blocks, pasted into one file, are a scenario that loads (they were refused: params
    given to the built-in law, roll_legs beside target_bank_deg), judging the roll it commands."""
    import tomllib
    text = "\n".join(line[4:] for line in (DOCS / "scenario-format.md").read_text(encoding="utf-8").splitlines()
                     if line.startswith("    "))
    path = tmp_path / "my-roll.toml"
    path.write_text(text, encoding="utf-8")
    assert "controller" in tomllib.loads(text) and "atmosphere" in tomllib.loads(text)
    s = scen.load(path)
    assert s.name == "my-roll" and s.condition.mach == 0.7 and s.failures[0].surface == "rudder"
    assert dict(s.criteria.values)["target_bank_deg"] == -72.0   # the roll the block commands: +72 -> -72 deg


def test_campaign_format_page_shows_every_key_the_loader_accepts():
    from harness.campaign import spec as cspec
    (doc,) = [b for b in _indented_blocks(DOCS / "campaigns.md") if "base" in b]
    uniform = {"dist": "uniform", "low": 0.6, "high": 0.8}
    normal = {"dist": "normal", "mean": 0.7, "std": 0.05, "low": 0.6, "high": 0.8}
    minimal = {"name": "probe", "base": "alpha-pulse", "plants": ["truth"], "set": {"duration_s": 0.5},
               "grid": {"condition.altitude_ft": {"start": 9000.0, "stop": 10000.0, "num": 2}},
               "dispersions": {"samples": 2, "parameters": {"condition.mach": uniform, "condition.bank_deg": normal}},
               "pytest": {}}
    load = lambda raw: cspec.from_dict(raw, "probe.toml")  # noqa: E731

    def accepted(raw, *table):
        return _one_of(_accepted(load, raw, list(table), cspec.CampaignError))
    search = {**{k: v for k, v in minimal.items() if k != "grid"}, "search": {"objective": "least_damping"},
              "dispersions": {"parameters": {"condition.mach": uniform}}}
    params = doc["dispersions"]["parameters"]
    assert set(doc) == accepted(minimal)
    assert set(doc["dispersions"]) == accepted(minimal, "dispersions")
    assert set(doc["search"]) == accepted(search, "search")
    assert set(doc["pytest"]) == accepted(minimal, "pytest")
    assert set(doc["grid"]["condition.altitude_ft"]) == accepted(minimal, "grid", "condition.altitude_ft")
    assert set(params["failures[0].fraction"]) == accepted(minimal, "dispersions", "parameters", "condition.mach")
    assert set(params["failures[0].t_s"]) == accepted(minimal, "dispersions", "parameters", "condition.bank_deg")


def test_campaign_format_block_is_refused_as_one_file_as_the_page_says():
    """docs/campaigns.md says its every-key block, pasted as is, is refused ([search] with samples and a
    [grid]); without them, on one plant, it loads as a search."""
    from harness.campaign import spec as cspec
    (doc,) = [b for b in _indented_blocks(DOCS / "campaigns.md") if "base" in b]
    with pytest.raises(cspec.CampaignError, match="not with \\[search\\]"):
        cspec.from_dict(doc, "docs.toml")
    doc = {k: v for k, v in doc.items() if k != "grid"}
    doc["dispersions"] = {k: v for k, v in doc["dispersions"].items() if k != "samples"}
    doc["plants"] = ["jsbsim"]
    assert cspec.from_dict(doc, "docs.toml").name == "envelope"


def test_bank_capture_90_example_quotes_its_own_dry_run(capsys):
    """examples/bank-capture-90.toml's description quotes the bank its dry run prints (it said +70.3 deg,
    the continuous-time value; the dry run of the 10-ms steps says +70.8)."""
    from harness.cli import main
    path = ROOT / "examples" / "bank-capture-90.toml"
    assert main(["fly", str(path), "--dry-run"]) == 0
    reached = re.search(r"reaches ([+-][0-9.]+ deg)", capsys.readouterr().out).group(1)
    assert f"integrates to {reached} (`vvroll fly examples/bank-capture-90.toml --dry-run`" in \
        path.read_text(encoding="utf-8").replace("\n", " ")
