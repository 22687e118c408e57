"""What ``vvroll validate`` shows while it runs: an overall bar with an ETA and one bar per running
run (tqdm, on stderr, only on a terminal), and each run's summary as it finishes (stdout).

Progress is counted in simulated seconds (the unit the runs report); the ETA is tqdm's, from the
rate so far. Off a terminal there are no bars, and each summary line starts with
``[k/N, elapsed, ETA]`` instead.
"""

from __future__ import annotations

import sys
import time

from tqdm import tqdm


class ValidateProgress:
    """Callbacks for harness.execute.run_jobs over ``jobs`` (harness.execute.Job)."""

    def __init__(self, jobs, summarize, stream=None):
        self.jobs, self.summarize = jobs, summarize
        self.stream = stream or sys.stderr
        self.total_s = sum(j.scenario.duration_s for j in jobs)
        self.live = bool(getattr(self.stream, "isatty", lambda: False)())
        tqdm.monitor_interval = 0  # no monitor thread (workers are started from a fork server)
        self.overall = tqdm(total=round(self.total_s, 2), unit="sim s", desc="validate", position=0,
                            file=self.stream, disable=not self.live, dynamic_ncols=True,
                            bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f} sim s "
                                       "[{elapsed}<{remaining}]")
        self.bars, self.slots, self.done_s, self.t0, self.finished = {}, {}, {}, time.monotonic(), 0

    def _free_slot(self, i) -> int:
        used = set(self.slots.values())
        self.slots[i] = next(k for k in range(1, len(self.jobs) + 2) if k not in used)
        return self.slots[i]

    def on_start(self, i, attempt):
        job = self.jobs[i]
        self._advance(i, 0.0)  # a rerun starts from zero again
        if self.live:
            label = f"{job.scenario.name} on {job.plant}" + (" (again)" if attempt else "")
            self.bars[i] = tqdm(total=round(job.scenario.duration_s, 2), desc=label[:48], position=self._free_slot(i),
                                leave=False, file=self.stream, dynamic_ncols=True,
                                bar_format="  {desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f} s")

    def on_progress(self, i, t_s, _pid):
        self._advance(i, t_s)
        bar = self.bars.get(i)
        if bar is not None:
            bar.update(t_s - bar.n)

    def _advance(self, i, t_s):
        delta = t_s - self.done_s.get(i, 0.0)
        self.done_s[i] = t_s
        self.overall.update(delta)

    def on_done(self, i, result):
        self._advance(i, self.jobs[i].scenario.duration_s)
        bar = self.bars.pop(i, None)
        self.slots.pop(i, None)
        if bar is not None:
            bar.close()
        self.finished += 1
        lines = self.summarize(result)
        if not self.live:
            n = len(self.jobs)
            lines[0] = f"{f'[{self.finished:{len(str(n))}d}/{n}, {self._clock()}]':24s} {lines[0]}"
        for line in lines:
            tqdm.write(line, file=sys.stdout)
        sys.stdout.flush()

    def _clock(self) -> str:
        elapsed = time.monotonic() - self.t0
        done = sum(self.done_s.values())
        eta = f"ETA {elapsed * (self.total_s - done) / done:.0f} s" if done > 0 else "ETA ?"
        return f"{elapsed:.0f} s, {eta}"

    def close(self):
        for bar in self.bars.values():
            bar.close()
        self.overall.close()
