"""The report's figures for one scenario: which signals, which reference lines, which caption.

Runs of a paper manoeuvre (scenario group "paper" or "beyond the paper" with a paper claim set)
get the paper's figure numbers (Figs. 2-6 roll, 7-9 alpha pulse, 10-12 beta pulse) and the
paper's reference lines (the thresholds of harness.metrics' claims drawn where they apply).
Custom runs get neither: their reference lines come from the run's own settings (its limiter's
rate bound) and its verdicts, so a 60 deg run never shows +/-72 deg.

Every run's figures draw the targets its general criteria judged (metrics.json: each verdict's
``target``, made by harness.criteria, harness.targets.Target): the band, bound or line on the panel
of the judged signal, over the judged window, and the deadline as a vertical line, in the words of
the verdict; a target whose signal has no panel above gets one in a last figure ("judged targets").
Nothing here computes a target: what is drawn is what was judged.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from reports import document, plots
from reports.figures_difference import DIFF_CHANNELS, diff_series, difference_figure, plant_difference  # noqa: F401
from reports.plots import Panel, Ref

DEG = 180.0 / math.pi
PAPER_GROUPS = ("paper", "beyond the paper")
PAPER_KINDS = ("roll", "alpha_pulse", "beta_pulse")
RATE_BOUND_RAD_S = 1.0  # the paper's LP rate bound (Fig. 6 text: "saturates in rate (1 rad/s)")

PAPER_CAPTIONS = {"Fig. 2": "Roll rate command tracking", "Fig. 3": "Angles α and β for roll input",
                  "Fig. 4": "Bank angle change for roll input", "Fig. 5": "Angular rates for roll input",
                  "Fig. 6": "Surface deflection rates", "Fig. 7": "Alpha command tracking",
                  "Fig. 8": "Angular rates for pitch input", "Fig. 9": "Surface deflection rates",
                  "Fig. 10": "Beta command tracking", "Fig. 11": "Angular rates for directional input",
                  "Fig. 12": "Surface deflection rates"}

P = (r"$P_{stab}$ (rad/s)", ("p_stab_rad_s", "P"))
Q = (r"$Q$ (rad/s)", ("q_rad_s", "Q"))
R = (r"$R_{stab}$ (rad/s)", ("r_stab_rad_s", "R"))
ALPHA = (r"$\alpha_{stab}$ (deg)", ("alpha_stab_deg", r"$\alpha$"))
BETA = (r"$\beta$ (deg)", ("beta_deg", r"$\beta$"))
PHI = (r"bank $\phi_{stab}$ (deg)", ("phi_deg", r"$\phi$"))
RATES = [(r"$\dot\delta_e$ (rad/s)", ("de_rate_rad_s", "elevator rate")),
         (r"$\dot\delta_a$ (rad/s)", ("da_rate_rad_s", "aileron rate")),
         (r"$\dot\delta_r$ (rad/s)", ("dr_rate_rad_s", "rudder rate"))]


def _band(y0: float, half: float, label: str, t0=None, t1=None) -> tuple[Ref, Ref]:
    return Ref(label, y0 + half, t0=t0, t1=t1), Ref(label, y0 - half, t0=t0, t1=t1)


def is_paper_run(info: dict) -> bool:
    sc = info["scenario"]
    return sc.get("group", "custom") in PAPER_GROUPS and sc.get("claims") in PAPER_KINDS


def _rate_refs(info: dict, paper: bool, claim_threshold: float | None = None) -> tuple:
    if paper:
        if claim_threshold is not None:  # what surface_rates_limited judged
            # the LP's 1 rad/s bound + 5 % for its discrete prediction (harness.metrics RATE_LIMIT_RAD_S)
            return _band(0.0, claim_threshold, f"paper: peak rate ≤ {claim_threshold:g} rad/s (LP bound + 5 %)")
        return _band(0.0, RATE_BOUND_RAD_S, "paper: LP rate bound ±1 rad/s")
    lim = info.get("controller_settings", {}).get("limiter", {})
    bound = lim.get("rate_limit_rad_s")
    if lim.get("enabled") and bound:
        return _band(0.0, float(bound), f"this run's LP rate bound ±{float(bound):g} rad/s")
    return ()


def target_refs(target: dict) -> tuple[Ref, ...]:
    """The reference lines of one judged target (metrics.json form of harness.targets.Target): a band
    (value +/- tol) or a bound (value), about another column when it names one, over its window, and
    its deadline; all under the verdict's words, so one legend entry and one colour (shared with the other
    runs' targets of the same criterion: its ``legend_key``, run_targets)."""
    label, v, tol = target["label"], float(target["value"]), target.get("tol")
    about, t0, t1 = target.get("about") or "", target.get("t0_s"), target.get("t1_s")
    key = target.get("legend_key", "")
    ys = (v,) if tol is None else (v + float(tol), v - float(tol))
    refs = tuple(Ref(label, y, t0=t0, t1=t1, about=about, key=key) for y in ys)
    if target.get("deadline_s") is not None:
        refs += (Ref(label, t=float(target["deadline_s"]), key=key),)
    return refs


def run_targets(runs: list[dict], table: str = "history", claims: bool = True) -> list[dict]:
    """The targets the runs' verdicts judged, the paper's claims' (claims: on a paper run's figures only) and
    the general criteria's (each distinct one once: the plants' are mostly the command's, the same). Each with
    a ``legend_key``: targets of one criterion (the plants' own "β step 1: +6.01°" and "+5.98°") or of one label
    (a capture and a settling judged on one band) share it, so one legend entry and one colour; it is the first
    such target's label (a single run's targets keep their own labels as keys)."""
    out, sources = {}, {}
    for r in runs:
        m = r.get("metrics") or {}
        for kind, c in ([("claim", c) for c in (m.get("claims") or [])] if claims else []) + \
                [("criterion", c) for c in (m.get("criteria") or [])]:
            t = c.get("target")
            if t and t.get("table", "history") == table:  # one per line drawn: a plant's own initial value is its own
                k = tuple(str(t.get(f)) for f in ("label", "value", "tol", "about", "t0_s", "t1_s", "deadline_s"))
                out.setdefault(k, t)
                sources.setdefault(k, set()).add((kind, str(c.get("claim_id"))))
    # one meaning: the targets linked by a shared label or a shared criterion (union-find over both)
    parent = {}

    def root(x):
        while parent.setdefault(x, x) != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for k, t in out.items():
        for node in [("label", str(t["label"]))] + sorted(sources[k]):
            parent[root(node)] = root(("label", str(t["label"])))
    first = {}
    for t in out.values():
        first.setdefault(root(("label", str(t["label"]))), str(t["label"]))
    return [dict(t, legend_key=first[root(("label", str(t["label"])))]) for t in out.values()]


def _with_targets(panels: list[Panel], targets: list[dict]) -> list[Panel]:
    """Each panel with the targets judged on its signal added to its reference lines."""
    return [replace(p, refs=tuple(p.refs) + tuple(ref for t in targets if t["signal"] == p.signal[0]
                                                   for ref in target_refs(t))) for p in panels]


TARGET_PANELS = {"phi_deg": PHI, "p_stab_rad_s": P, "q_rad_s": Q, "r_stab_rad_s": R, "alpha_stab_deg": ALPHA,
                 "beta_deg": BETA, **{sig[0]: (lab, sig) for lab, sig in RATES}}


def commanded_kind(df) -> str:
    """The figure layout of a custom run, from what its pilot commanded: "roll" (a roll, or nothing:
    the held turn's bank, P, alpha, beta), "alpha_pulse" (alpha only) or "beta_pulse" (beta only)."""
    if df is None or df.empty:
        return "roll"
    if "p_pilot_rad_s" in df and np.any(np.abs(df.p_pilot_rad_s.values) > 1e-12):
        return "roll"
    alpha = "alpha_pilot_deg" in df and np.any(np.abs(df.alpha_pilot_deg.values) > 1e-9)
    beta = "beta_pilot_deg" in df and np.any(np.abs(df.beta_pilot_deg.values - df.beta_deg.values[0]) > 1e-9)
    return "alpha_pulse" if alpha else ("beta_pulse" if beta else "roll")


def _initial(series, col) -> float:
    for s in series:
        if s.has(col):
            return float(s.col(col)[0])
    return 0.0


def _claim_threshold(runs: list[dict], claim_id: str) -> float | None:
    """A paper claim's threshold as the runs' metrics.json judged it (None: not judged here)."""
    for r in runs:
        for c in (r.get("metrics") or {}).get("claims", []) or []:
            if c.get("claim_id") == claim_id and c.get("threshold") is not None:
                return float(c["threshold"])
    return None


def _specs(kind: str, paper: bool, info: dict, series, rate_claim_rad_s: float | None = None
           ) -> list[tuple[str, str, list[Panel]]]:
    """(paper figure or "", caption, panels) for the scenario's manoeuvre."""
    rate_refs = _rate_refs(info, paper, rate_claim_rad_s)
    rates = [Panel(lab, sig, refs=rate_refs) for lab, sig in RATES]
    p0, q0, r0, b0 = (_initial(series, c) for c in ("p_stab_rad_s", "q_rad_s", "r_stab_rad_s", "beta_deg"))
    pp = paper  # paper reference lines only on paper runs
    if kind == "alpha_pulse":
        return [
            ("Fig. 7", "α tracking: α against its handling-qualities model (pilot input, HQ model, "
                       "LP-relaxed reference) and the off-axis β", [
                Panel(*ALPHA, commands=(("alpha_pilot_deg", "pilot"), ("alpha_hq_deg", "HQ model"),
                                        ("alpha_ref_deg", "relaxed ref"))),
                Panel(*BETA, refs=())]),
            ("Fig. 8", "angular rates: P, R and Q — no cross-coupling into roll and yaw", [
                Panel(*P, refs=()),
                Panel(*R, refs=()),
                Panel(*Q)]),
            ("Fig. 9", "surface deflection rates: elevator, aileron and rudder — only small elevator rates", rates)]
    if kind == "beta_pulse":
        return [
            ("Fig. 10", "β tracking: β against its handling-qualities model (pilot input, HQ model, "
                        "LP-relaxed reference) and the off-axis α", [
                Panel(*BETA, commands=(("beta_pilot_deg", "pilot"), ("beta_hq_deg", "HQ model"),
                                       ("beta_ref_deg", "relaxed ref"))),
                Panel(*ALPHA, refs=())]),
            ("Fig. 11", "angular rates: P, R and Q — roll coupling held small", [
                Panel(*P, refs=()),
                Panel(*R), Panel(*Q)]),
            ("Fig. 12", "surface deflection rates: elevator, aileron and rudder — the rudder reaches "
                        "its rate bound, the LP limits the β command", rates)]
    # context, not judged: the claims' own lines come from their targets (metrics.json)
    bank_refs = (Ref("paper: ±72° (level-turn bank)", 72.0), Ref("paper: ±72° (level-turn bank)", -72.0)) if pp else ()
    return [
        ("Fig. 2", "roll rate: pilot input, prefiltered, LP-relaxed reference and P", [
            Panel(*P, commands=(("p_pilot_rad_s", "pilot"), ("p_prefilt_rad_s", "prefiltered"),
                                ("p_ref_rad_s", "relaxed ref")),
                  refs=())]),
        ("Fig. 3", "aerodynamic angles: α and β with their LP-relaxed references — the aircraft is not unloaded", [
            Panel(*ALPHA, commands=(("alpha_pilot_deg", "pilot"), ("alpha_hq_deg", "HQ model"),
                                    ("alpha_ref_deg", "relaxed ref")) if not pp else (("alpha_ref_deg", "relaxed ref"),),
                  refs=()),
            Panel(*BETA, commands=(("beta_ref_deg", "relaxed ref"),),
                  refs=(Ref("paper: β command β0 → −β0 (context)", b0),
                        Ref("paper: β command β0 → −β0 (context)", -b0)) if pp else ())]),
        ("Fig. 4", "bank angle: φ of the stability frame", [Panel(*PHI, refs=bank_refs)]),
        ("Fig. 5", "pitch and yaw rates: Q and R — Q returns to trim, R reverses polarity", [
            Panel(*Q, refs=()),
            Panel(*R, refs=())]),
        ("Fig. 6", "surface deflection rates: elevator, aileron and rudder", rates)]


SURFACE_GM = ("disk_gm_de_db", "disk_gm_da_db", "disk_gm_dr_db")
SURFACE_PM = ("disk_pm_de_deg", "disk_pm_da_deg", "disk_pm_dr_deg")


def _criterion_threshold(runs: list[dict], claim_id: str, default: float) -> float:
    for r in runs:
        for c in r["metrics"].get("criteria", []):
            if c.get("claim_id") == claim_id:
                return float(c["threshold"])
    return default


def margins_figure(runs: list[dict], by_case: bool, name: str, all_runs: list[dict]) -> document.Figure:
    """Frozen-time disk margins against time: the least over the three loops broken one at a time (what
    disk_gain_margin / disk_phase_margin judge) and the multi-loop gain margin, with their thresholds."""
    aug = []
    for r in runs:
        m = r["modes"].copy()
        m["disk_gm_loop_db"] = m[list(SURFACE_GM)].min(axis=1)
        m["disk_pm_loop_deg"] = m[list(SURFACE_PM)].min(axis=1)
        aug.append({**r, "modes": m})
    gm_thr = _criterion_threshold(all_runs, "disk_gain_margin", 6.0)
    pm_thr = _criterion_threshold(all_runs, "disk_phase_margin", 45.0)
    series = plots.make_series(aug, by_case, table="modes")
    # two short lines a label: one line each was taller than its 0.8-in panel (the labels ran into each other and
    # "multi-loop disk gain margin (dB)" was cut at the figure's edge)
    panels = [Panel("disk gain\nmargin (dB)", ("disk_gm_loop_db", "least of the 3 loops"),
                    refs=(Ref(f"criterion {gm_thr:g} dB (MIL-F-9490D)", gm_thr),)),
              Panel("disk phase\nmargin (deg)", ("disk_pm_loop_deg", "least of the 3 loops"),
                    refs=(Ref(f"criterion {pm_thr:g} deg (MIL-F-9490D)", pm_thr),)),
              Panel("multi-loop disk\ngain margin (dB)", ("disk_gm_multi_db", "all 3 loops at once"),
                    refs=(Ref(f"{gm_thr:g} dB", gm_thr),))]
    fig = plots.overlay(series, panels, f"{name}: frozen-time stability margins at the actuator commands",
                        reuse=True)
    return _figure(fig, "Frozen-time disk margins every 0.1 s, the loop broken at the elevator, aileron and rudder "
                   "commands (controller.margins): the least of the three loops broken one at a time (the others "
                   "closed), as disk_gain_margin and disk_phase_margin judge it, and all three perturbed at once. Each "
                   "is the margin of the LTI loop the law forms at that instant (its first-move gain around the model "
                   "frozen there), not a margin of the nonlinear, time-varying loop or of the LP limiter; 0 where that "
                   "loop is already unstable.", _drawn_signals(panels, "modes"), categories=("margins",))


def _paper_damping_ref(runs: list[dict]) -> tuple:
    """The paper group's analysis claim on damping (0.1: ours, the paper gives no number), with its basis."""
    for r in runs:
        for c in r["metrics"].get("claims", []):
            if c.get("claim_id") == "closed_loop_damped":
                return (Ref(f"paper group: ζ ≥ {c['threshold']:g} (ours: the paper gives none; between "
                            "MIL-F-8785C's 0.02 and 0.19)", float(c["threshold"])),)
    return ()


KEY_FIGURES = {"roll": ("Fig. 2", "Fig. 4", "Fig. 3", "Fig. 6"), "alpha_pulse": ("Fig. 7", "Fig. 8", "Fig. 9"),
               "beta_pulse": ("Fig. 10", "Fig. 11", "Fig. 12")}  # the body's page; the rest to the appendix
KEY_COUNT = 4  # figures on a scenario's page at most (two rows of two at their printed size)
PAGE_IN = 8.9  # height on an A4 page for the key figures (inches, below the scenario's heading and text)
DPI = 150  # the scenario figures' pixels per inch: 548 px across, at their printed width (3.65 in)


def _figure(fig, caption: str, signals, paper_figure: str = "", categories: tuple = (), key: bool = False):
    out = document.Figure(plots.png_b64(fig, DPI), caption, paper_figure, size="half",
                          signals=tuple(sorted(set(signals))), categories=categories, key=key)
    out.height_in = float(fig.get_size_inches()[1])
    return out


def _text_in(f) -> float:
    """The printed height of a half figure's mark box and caption (6.5 pt, ~70 characters a line)."""
    lines = -(-len(f.caption) // 70)
    if f.mark is not None:
        lines += -(-len(f.mark.headline) // 70) + sum(-(-len(i) // 66) for i in f.mark.items)
    return 0.15 + 0.105 * lines


def page_height_in(figs: list) -> float:
    """The height the figures take laid out two to a row, in order (marks and captions included)."""
    return sum(max(f.height_in + _text_in(f) for f in figs[i:i + 2]) for i in range(0, len(figs), 2))


def choose_key(figs: list) -> None:
    """The scenario page's figures: the manoeuvre's own first, then those whose verdicts did not all pass
    (worst first), as many as fit one page; the others go to the appendix (key False)."""
    from reports import marks
    candidates = [f for f in figs if f.key] + sorted(
        (f for f in figs if not f.key and f.mark and f.mark.kind != "PASS"),
        key=lambda f: -marks.SEVERITY.get(f.mark.kind, 2))
    chosen = []
    for f in candidates:
        if len(chosen) < KEY_COUNT and page_height_in(chosen + [f]) <= PAGE_IN:
            chosen.append(f)
    for f in figs:
        f.key = any(f is c for c in chosen)


def _drawn_signals(panels: list[Panel], table: str = "history") -> list[tuple[str, str]]:
    return [(table, p.signal[0]) for p in panels]


EPS_PANELS = ((Panel(r"$\epsilon_P$ (rad/s)", ("eps_p", r"$\epsilon_P$")), "ε_P", "rad/s"),
              (Panel(r"$\epsilon_\alpha$ (deg)", ("eps_alpha", r"$\epsilon_\alpha$"), scale=DEG), "ε_α", "deg"),
              (Panel(r"$\epsilon_\beta$ (deg)", ("eps_beta", r"$\epsilon_\beta$"), scale=DEG), "ε_β", "deg"))
EPS_ZERO, EPS_ZERO_TEXT = 1e-9, "1e-9"  # |ε| at most this (rad/s, rad) on every run: no relaxation (round-off ~1e-28)


def eps_panels(series) -> tuple[list[Panel], str]:
    """The LP relaxation's panels to draw and the caption's words for those left out: a reference's ε that is
    numerically zero on every run (|ε| <= EPS_ZERO; its panel showed round-off of ~1e-30 magnified to full height,
    its offset text over the legend) is named with its largest |ε| instead. At least one panel is drawn; a column
    with no value on any run (a law without the LP) is drawn as before (empty)."""
    drawn, quiet = [], []
    for panel, name, unit in EPS_PANELS:
        values = [np.abs(s.df[panel.signal[0]].to_numpy(dtype=float)) for s in series if panel.signal[0] in s.df]
        finite = np.concatenate([v[np.isfinite(v)] for v in values]) if values else np.empty(0)
        if finite.size and float(finite.max()) <= EPS_ZERO:
            quiet.append((panel, f"{name} (largest {float(finite.max()) * panel.scale:.2g} {unit})"))
        else:
            drawn.append(panel)
    if not drawn:
        drawn.append(quiet.pop(0)[0])
    if not quiet:
        return drawn, ""
    return drawn, (f" Not drawn, zero on every run (|ε| ≤ {EPS_ZERO_TEXT} rad or rad/s: no relaxation beyond the "
                   f"solver's round-off): {', '.join(text for _, text in quiet)}.")


def scenario_figures(runs: list[dict], by_case: bool) -> list[document.Figure]:
    """The figures of one scenario's runs (one or several configurations, one or two plants), each with
    the signals it draws and its verdict mark (reports.marks); the key ones (the manoeuvre's own figures)
    flagged for the scenario's page."""
    from reports import marks
    info = runs[0]["info"]
    name = runs[0]["scenario"]
    paper = is_paper_run(info)
    flown = [r for r in runs if not r["df"].empty]
    kind = info["scenario"].get("claims") if paper else commanded_kind(flown[0]["df"] if flown else None)
    series = plots.make_series(flown, by_case)
    targets = run_targets(runs, claims=paper)  # a custom run's figures carry no paper lines
    key_numbers = KEY_FIGURES.get(kind, ())
    out, drawn = [], set()
    for fig_no, caption, panels in _specs(kind, paper, info, series, _claim_threshold(runs, "surface_rates_limited")):
        title, _, detail = caption.partition(": ")
        panels = _with_targets(panels, targets)
        drawn |= {p.signal[0] for p in panels}
        fig = plots.overlay(series, panels, f"{name}: {title}", reuse=True)
        key = fig_no in key_numbers
        if paper:
            out.append(_figure(fig, f"{PAPER_CAPTIONS[fig_no]}: {detail}. Thin dashed lines: the paper's thresholds "
                               "(harness.metrics claims) and the targets the general criteria judged.",
                               _drawn_signals(panels), fig_no, key=key))
        else:  # no paper expectations (after the dash) for a custom manoeuvre
            head = title[0].upper() if title[0].isascii() else title[0]  # "α tracking", not "Α tracking"
            out.append(_figure(fig, f"{head}{title[1:]}: {detail.split(' — ')[0]}. Dashed: the targets the criteria "
                               "judged.", _drawn_signals(panels), key=key))
    extra = [Panel(*TARGET_PANELS[sig], refs=()) for sig in dict.fromkeys(t["signal"] for t in targets)
             if sig not in drawn and sig in TARGET_PANELS]
    if extra:
        panels = _with_targets(extra, targets)
        fig = plots.overlay(series, panels, f"{name}: judged targets", reuse=True)
        out.append(_figure(fig, "Judged targets on signals not drawn above (holds of the channels not commanded): "
                           "the bands the criteria judged.", _drawn_signals(panels)))
    eps, quiet = eps_panels(series)
    fig = plots.overlay(series, eps, f"{name}: LP relaxation", reuse=True)
    out.append(_figure(fig, "LP relaxation ε of the three references (0 where the limiter is inactive)." + quiet,
                       _drawn_signals(eps)))
    with_modes = [r for r in flown if not r["modes"].empty]
    if with_modes:
        mseries = plots.make_series(with_modes, by_case, table="modes")
        panels = _with_targets([Panel("least damping ratio ζ (–)", ("min_damping", r"$\zeta_{min}$"),
                                      refs=_paper_damping_ref(runs)),
                                Panel("max Re(s) (1/s)", ("max_real_s_1_s", "max Re s"))], run_targets(runs, "modes"))
        fig = plots.overlay(mseries, panels, f"{name}: frozen-time closed loop", reuse=True)
        out.append(_figure(fig, "Frozen-time closed loop every 0.1 s (the law around the reduced model of the aircraft "
                           "as damaged): least damping ratio and largest pole real part.",
                           _drawn_signals(panels, "modes")))
    with_margins = [r for r in with_modes if {"disk_gm_de_db", "disk_pm_de_deg", "disk_gm_multi_db"} <= set(r["modes"])]
    if with_margins:
        out.append(margins_figure(with_margins, by_case, name, runs))
    difference = plant_difference(flown, name)
    if difference is not None:
        out.append(_figure(*difference, ()))
    marks.mark_figures(out, runs, paper)
    choose_key(out)
    return out
