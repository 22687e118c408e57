"""The report's figures drawn while ``vvroll validate`` still flies (harness/cli/validate.py).

validate's own process mostly waits on its flying workers. When every run of a scenario has finished,
validate calls :meth:`EarlyFigures.scenario_done`; a thread of that process then loads those run
folders and draws the scenario's figures (reports.build.draw_scenario: the figures build_document
draws for that scenario among all the runs, the same bytes), one scenario at a time, beside the
flying. :meth:`EarlyFigures.finish` lets the scenario under way end (the ones still queued are left)
and gives the runs loaded and the figures drawn to reports.build.build_report, which loads and draws
only the rest, in its worker processes. A scenario whose drawing raised is simply left to the report
(which then raises, or draws it, as without this). The thread is a daemon: Ctrl-C is the main
thread's (validate's run loop), and an exit does not wait for it. It imports the report's modules at
its first scenario, after validate has forked its flying workers (a worker forked again after a death
while the thread draws inherits only the forking thread; it never imports or draws a figure).

Before its first figure the thread moves the process's heap (the harness's imports, JSBSim, CVXPY's
problems, matplotlib, the first runs) out of the cyclic collector's sight (gc.freeze): each full
collection the figures' garbage triggers then examines only what was made since (over validate's heap
a full collection was 0.12-0.21 s, two or three of them while the runs flew, and 0.12 s more for the
report's own gc.collect; ~0.02 s each frozen). The heap stays frozen for the report:
reports.build.build_document gives it back (gc.unfreeze) after its figures; a caller that builds no
report after :meth:`EarlyFigures.finish` calls gc.unfreeze itself if it goes on.
"""

from __future__ import annotations

import gc
import queue
import threading
from dataclasses import dataclass, field
from pathlib import Path


@dataclass
class Drawn:
    """What was ready when validate's runs ended: ``runs`` (folder -> reports.runs.load_run's dict) and
    ``figures`` (scenario name -> (its folders in report order, its figures))."""

    runs: dict = field(default_factory=dict)
    figures: dict = field(default_factory=dict)


class EarlyFigures:
    def __init__(self, plants: list[str]):
        self.plants = list(plants)
        self.drawn = Drawn()
        self._tasks: queue.Queue = queue.Queue()
        self._stop = threading.Event()
        self._frozen = False  # the heap moved out of the collector's sight before the first figure
        self._thread = threading.Thread(target=self._serve, name="vvroll-early-figures", daemon=True)
        self._thread.start()

    def scenario_done(self, name: str, run_dirs: list[Path]) -> None:
        """Every run of scenario ``name`` has ended, in these folders (in the report's order)."""
        self._tasks.put((name, [Path(d) for d in run_dirs]))

    def _serve(self) -> None:
        while not self._stop.is_set():
            try:
                name, dirs = self._tasks.get(timeout=0.05)
            except queue.Empty:
                continue
            try:
                # imported at the first task, not at the start: validate forks its flying workers first (a
                # module half-imported by this thread at a fork would stay locked in the child)
                from reports.build import draw_scenario, load_run
                runs = [self.drawn.runs[d] if d in self.drawn.runs else load_run(d) for d in dirs]
                self.drawn.runs.update(zip(dirs, runs))
                if not self._frozen:
                    gc.freeze()  # no gc.collect() first: over this heap it costs ~0.1 s (module docstring)
                    self._frozen = True
                self.drawn.figures[name] = (tuple(dirs), draw_scenario(runs, self.plants))
            except Exception:  # noqa: BLE001 - the report draws it again and says what is wrong
                self.drawn.figures.pop(name, None)
            finally:
                self._tasks.task_done()

    def finish(self, wait: bool = False) -> Drawn:
        """Stop after the scenario under way (``wait``: after every scenario handed in); what is drawn
        (the rest is the report's to draw)."""
        if wait:
            self._tasks.join()
        self._stop.set()
        self._thread.join()
        return self.drawn
