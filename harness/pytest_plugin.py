"""vvroll's pytest plugin (entry point ``pytest11: vvroll``; reference: docs/pytest.md).

Scenario and campaign TOML files become test items (harness.pytest_items); options:

  --vvroll-plant truth|jsbsim|both  plants flown (default both; JSBSim items are marked ``slow``)
  --vvroll-out DIR                  where the runs are kept (default: a folder of the session's
                                    temporary directory); a second session replaces the run
                                    folders of the items it runs and rewrites DIR/vvroll-session.json
  --vvroll-report DIR               one HTML + PDF report of every run of the session, at the end
  --vvroll-workers N                runs flown by N worker processes before the tests judge them
                                    (harness.execute); with pytest-xdist (-n) each xdist worker
                                    flies its own items and this is ignored
  ini vvroll_files                  file name patterns (default test_*.toml)

The measured value of every verdict goes to the JUnit XML as each test case's ``<system-out>``
(written by the plugin, so under pytest's default ``junit_logging = no`` and ``junit_family =
xunit2``, no warning), and to ``<xml stem>.vvroll.csv`` beside it (one row per verdict). Non-gating
FAILs are listed in the terminal summary section "vvroll findings". Fixtures: ``vvroll_fly``
(session-cached harness.api.fly, runs under tmp_path_factory) and ``vvroll_load`` (harness.api.load_run).
"""

from __future__ import annotations

import argparse
import fnmatch
from pathlib import Path

import pytest

from harness.pytest_items import SELECTED_PLANTS, SESSION, ScenarioItem, VvrollFile, VvrollItem, session_state

PLANT_CHOICES = {"truth": ("truth",), "jsbsim": ("jsbsim",), "both": ("truth", "jsbsim")}
SESSION_FILE = "vvroll-session.json"


def _workers(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number of processes >= 1, got {text!r}")
    from harness.campaign.engine import EngineError, check_local_workers
    try:
        check_local_workers(n)  # a campaign item's local cluster has as many
    except EngineError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("--workers: ")) from None
    return n


def pytest_addoption(parser: pytest.Parser) -> None:
    g = parser.getgroup("vvroll", "vvroll scenario files (docs/pytest.md)")
    g.addoption("--vvroll-plant", choices=sorted(PLANT_CHOICES), default="both",
                help="plants to fly each scenario file on (default both; JSBSim items are marked slow)")
    g.addoption("--vvroll-out", metavar="DIR", default=None,
                help="keep the runs in DIR/<file's folder>/<file stem>/<plant> (default: the session's temporary "
                     "folder); a second session replaces the runs of the items it runs")
    g.addoption("--vvroll-report", metavar="DIR", default=None,
                help="write one report (report.html, report.pdf) of all the session's runs into DIR at the end")
    g.addoption("--vvroll-workers", metavar="N", type=_workers, default=1,
                help="fly the runs on N worker processes before the tests judge them (ignored under pytest-xdist, "
                     "whose workers each fly their own)")
    parser.addini("vvroll_files", type="args", default=["test_*.toml"],
                  help="glob patterns of the scenario and campaign files collected as tests (default test_*.toml)")


class Session:
    """The plugin's state and session hooks for one pytest process (registered as a plugin): the
    options, the records of the items judged here (on the xdist controller: every worker's), the runs
    flown beforehand by --vvroll-workers, the report built at the end."""

    def __init__(self, config: pytest.Config):
        self.config = config
        self.is_worker = hasattr(config, "workerinput")  # a pytest-xdist worker
        self.workers = 1 if self.is_worker else config.getoption("vvroll_workers")
        out = config.getoption("vvroll_out")
        self.given_out = Path(out).resolve() if out else None
        report = config.getoption("vvroll_report")
        self.report = Path(report).resolve() if report else None
        self.records: list[dict] = []
        self.prefetched: dict = {}
        self.built: tuple = ()
        self.report_error = ""
        self.report_warnings: list[str] = []
        self._pending_xml: dict = {}
        self._temp_out: Path | None = None

    def out_root(self) -> Path:
        if self.given_out is not None:
            return self.given_out
        if self._temp_out is None:
            factory = getattr(self.config, "_tmp_path_factory", None)  # pytest's own (tmp_path_factory)
            if factory is not None:
                self._temp_out = factory.getbasetemp() / "vvroll"
            else:  # pragma: no cover (the tmpdir plugin disabled)
                import tempfile
                self._temp_out = Path(tempfile.mkdtemp(prefix="vvroll-runs-"))
        return self._temp_out

    @pytest.hookimpl(wrapper=True)
    def pytest_runtestloop(self, session: pytest.Session):
        items = [i for i in session.items if isinstance(i, ScenarioItem)]
        if self.workers > 1 and items and not session.config.option.collectonly:
            self._prefetch(items)
        return (yield)

    def _prefetch(self, items: list) -> None:
        """Fly every scenario item's run on ``self.workers`` processes (harness.execute.run_jobs: a dead
        worker costs only its run); each item then judges its run. Worker output goes to <out>/logs/."""
        from harness import execute
        from harness.rundir import slug
        terminal = self.config.pluginmanager.get_plugin("terminalreporter")
        if terminal is not None:
            terminal.write_line(f"vvroll: flying {len(items)} runs on {self.workers} worker processes ...")
        logs = self.out_root() / "logs"
        jobs = [execute.Job(i.loaded, i.plant, i.folder, logs / f"{slug(i.nodeid)}.log") for i in items]
        outcome = execute.run_jobs(jobs, self.workers, force=True)
        by_folder = {(j.out_dir, j.plant): i for i, j in zip(items, jobs)}
        for result in outcome.results:
            self.prefetched[by_folder[(Path(result.out_dir), result.plant)].nodeid] = result
        if outcome.interrupted:
            raise KeyboardInterrupt("vvroll: interrupted while flying the runs")

    @pytest.hookimpl(tryfirst=True)
    def pytest_runtest_logreport(self, report) -> None:
        """On the controller (or the only process): keep each item's record; write its verdicts into the
        JUnit XML as the test case's <system-out> at teardown (after a <failure>, the order xunit2 wants)."""
        if self.is_worker:
            return
        key = (report.nodeid, getattr(report, "node", None))
        record = getattr(report, "vvroll", None)
        if report.when == "call" and record:
            self.records.append(record)
            self._pending_xml[key] = record
        elif report.when == "teardown" and key in self._pending_xml:
            from harness.pytest_outputs import add_system_out
            add_system_out(self.config, report, self._pending_xml.pop(key))

    def pytest_sessionfinish(self, session: pytest.Session) -> None:
        if self.is_worker:
            return
        from harness import pytest_outputs
        pytest_outputs.write_companion_csv(self.config, self.records)
        if self.given_out is not None and self.records:
            pytest_outputs.write_session_file(self.given_out / SESSION_FILE, self.records)
        if self.report is not None:
            self.built, self.report_error, self.report_warnings = pytest_outputs.build_session_report(
                self.records, self.report)

    def pytest_terminal_summary(self, terminalreporter) -> None:
        if self.is_worker or not (self.records or self.report_error):
            return
        from harness.pytest_outputs import summary_lines
        findings, tail = summary_lines(self)
        if findings:
            terminalreporter.write_sep("=", "vvroll findings (FAILs that do not gate)", yellow=True)
            for line in findings:
                terminalreporter.write_line(line)
        terminalreporter.write_sep("-", "vvroll")
        for line in tail:
            terminalreporter.write_line(line)


def _check_folder_option(flag: str, path: Path | None) -> None:
    if path is not None and path.exists() and not path.is_dir():
        raise pytest.UsageError(f"{flag} {path}: is a file, not a folder")


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "slow: JSBSim runs (vvroll); `-m \"not slow\"` skips them")
    config.stash[SELECTED_PLANTS] = PLANT_CHOICES[config.getoption("vvroll_plant")]
    state = config.stash[SESSION] = Session(config)
    _check_folder_option("--vvroll-out", state.given_out)
    _check_folder_option("--vvroll-report", state.report)
    config.pluginmanager.register(state, "vvroll-session")


def pytest_collect_file(parent: pytest.Collector, file_path: Path):
    if file_path.suffix == ".toml" and any(fnmatch.fnmatch(file_path.name, p) for p in parent.config.getini("vvroll_files")):
        return VvrollFile.from_parent(parent, path=file_path)
    return None


def pytest_report_header(config: pytest.Config) -> str:
    state = session_state(config)
    where = state.given_out or "the session's temporary folder"
    workers = f", {state.workers} worker processes" if state.workers > 1 else ""
    if getattr(config.option, "numprocesses", None) and state.workers > 1:  # pytest-xdist's -n
        workers = "; --vvroll-workers ignored: the xdist workers (-n) each fly their own tests"
    return f"vvroll: plants {', '.join(config.stash[SELECTED_PLANTS])}; runs into {where}{workers}"


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call):
    report = yield
    if isinstance(item, VvrollItem) and call.when == "call" and item.record is not None:
        report.vvroll = item.record  # a plain dict: crosses xdist's pipe to the controller
    return report


@pytest.fixture(scope="session")
def vvroll_fly(tmp_path_factory):
    """``vvroll_fly(scenario, plant="truth", strict=False, **overrides)``: harness.api.fly, cached for
    the session (the same scenario as flown, plant and overrides fly once; the Result is shared, do not
    change it), each run in a folder under tmp_path_factory. ``strict``: raise harness.api.GatingFailure
    (a test failure) listing every gating FAIL."""
    from harness import api
    from harness import scenario as scen
    from harness.run import scenario_digest
    from harness.verdict_text import failure_text
    cache: dict = {}

    def fly(scenario, plant: str = "truth", strict: bool = False, **overrides):
        s = scenario if isinstance(scenario, scen.Scenario) else scen.resolve(str(scenario))
        s = api.with_overrides(s, **overrides)
        key = (scenario_digest(s), plant)
        if key not in cache:
            cache[key] = api.fly(s, plant=plant, out=tmp_path_factory.mktemp("vvroll-fly"))
        results = cache[key]
        flown = list(results.values()) if isinstance(results, dict) else [results]
        bad = [r for r in flown if not r.passed]
        if strict and bad:
            raise api.GatingFailure("\n".join(failure_text(r, r.path) for r in bad), flown)
        return results

    return fly


@pytest.fixture(scope="session")
def vvroll_load():
    """``vvroll_load(path)``: a run folder (e.g. one a --vvroll-out session kept) as a harness.api.Result."""
    from harness.api import load_run
    return load_run
