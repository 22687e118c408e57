"""Property tests of the campaign loader (issue 27), as tests/test_scenario_fuzz.py does for scenarios:
whatever the document, ``harness.campaign.spec.from_dict`` and ``load`` give a Campaign or raise
CampaignError (one line) — never another exception, never a hang.

Documents are the built-in campaigns and two small test campaigns (grid, search), parsed from
their TOML and mutated at random paths (a value replaced by an arbitrary TOML value, a key
removed, an unknown key added), plus arbitrary bytes as a file. The validation of cases is cut
to a few per document (EAGER_CASES) so that each example stays fast; its limits are tested in
tests/test_campaign_files.py.
"""

import contextlib
import copy
import sys

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from harness.campaign import spec as cspec
from test_scenario_fuzz import VALUES, _get, _paths

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

GRID = """
name = "g"
base = "alpha-pulse"
plants = ["truth"]
[set]
duration_s = 0.5
[grid]
"condition.mach" = {start = 0.6, stop = 0.7, num = 2}
"controller.weights.q_alpha" = [10.0, 20.0]
"""
SEARCH = """
name = "s"
base = "alpha-pulse"
plants = ["truth"]
[dispersions]
seed = 3
[dispersions.parameters]
"condition.mach" = {dist = "uniform", low = 0.6, high = 0.8}
"commands.alpha_deg[0].amplitude" = {dist = "normal", mean = 6.0, std = 1.0, low = 4.0, high = 8.0}
[search]
objective = "least_damping"
budget_runs = 16
popsize = 2
refine_fraction = 0.25
"""
DOCS = {name: tomllib.loads((cspec.BUILTIN_DIR / f"{name}.toml").read_text()) for name in cspec.builtin_names()}
DOCS.update(grid=tomllib.loads(GRID), search=tomllib.loads(SEARCH))
SETTINGS = settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@contextlib.contextmanager
def _few_cases():
    saved = cspec.EAGER_CASES, cspec.EAGER_AXIS_VALUES
    cspec.EAGER_CASES, cspec.EAGER_AXIS_VALUES = 3, 3
    try:
        yield
    finally:
        cspec.EAGER_CASES, cspec.EAGER_AXIS_VALUES = saved


@st.composite
def mutated(draw):
    name = draw(st.sampled_from(sorted(DOCS)))
    raw = copy.deepcopy(DOCS[name])
    for _ in range(draw(st.integers(1, 3))):
        paths = [p for p in _paths(raw) if p]
        path = draw(st.sampled_from(paths))
        parent, key = _get(raw, path[:-1]), path[-1]
        action = draw(st.sampled_from(["replace", "replace", "replace", "delete", "add"]))
        if action == "replace":
            parent[key] = draw(VALUES)
        elif action == "delete":
            del parent[key]
        elif isinstance(parent, dict):
            parent[draw(st.sampled_from(["samples", "num", "seed", "budget_runs", "grid", "set", "x"]))
                   if draw(st.booleans()) else draw(st.text(max_size=12))] = draw(VALUES)
        else:
            parent.append(draw(VALUES))
    return raw


def _loads_or_refuses(call):
    try:
        with _few_cases():
            c = call()
    except cspec.CampaignError as exc:
        assert "\n" not in str(exc).strip() and len(str(exc)) < 3000, str(exc)[:300]
        return None
    assert isinstance(c, cspec.Campaign)
    assert 1 <= c.n_cases <= cspec.MAX_CASES
    return c


@SETTINGS
@given(mutated())
def test_any_mutation_of_a_campaign_loads_or_is_refused(raw):
    c = _loads_or_refuses(lambda: cspec.from_dict(raw, str(cspec.BUILTIN_DIR / "fuzz.toml")))
    if c is not None and not c.search:  # what loads makes its first cases (each a valid scenario or an error row)
        import itertools
        for case in itertools.islice(c.iter_cases(), 2):
            assert case.digest and case.plant in c.plants


@SETTINGS
@given(st.dictionaries(st.sampled_from(["name", "description", "base", "plants", "modes_every_s", "set", "grid",
                                         "dispersions", "search", "other"]), VALUES, max_size=8))
def test_any_top_level_table_loads_or_is_refused(raw):
    _loads_or_refuses(lambda: cspec.from_dict(raw, str(cspec.BUILTIN_DIR / "fuzz.toml")))


@settings(max_examples=100, deadline=None)
@given(st.one_of(st.binary(max_size=200), st.text(max_size=200).map(str.encode)))
def test_any_file_content_loads_or_is_refused(tmp_path_factory, data):
    path = tmp_path_factory.getbasetemp() / "fuzz-campaign.toml"
    path.write_bytes(data)
    _loads_or_refuses(lambda: cspec.load(path))


@pytest.mark.parametrize("doc", sorted(DOCS))
def test_the_documents_themselves_load(doc):
    assert _loads_or_refuses(lambda: cspec.from_dict(copy.deepcopy(DOCS[doc]), str(cspec.BUILTIN_DIR / "x.toml")))
