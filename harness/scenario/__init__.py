"""Scenarios: typed, loadable from TOML, validated before anything runs.

A scenario file (TOML) looks like::

    name = "my-roll"
    duration_s = 5.0
    group = "custom"                       # optional: paper | beyond the paper | custom (report sections)
    plants = ["truth", "jsbsim"]          # optional, default both
    claims = "roll"                        # optional: roll | alpha_pulse | beta_pulse | closed_loop (stability only)
    label = "my-roll+mach=0.6"             # optional display label of its runs (default: name)
    [condition]                            # optional, defaults: 10000 ft, M 0.7, bank 72 deg
    altitude_ft = 10000.0
    mach = 0.7
    bank_deg = 72.0                        # or load_factor_g = 3.0
    [commands]                             # each channel: a list of elements, summed
    roll_rate_rad_s = [{kind = "pulse", amplitude = -2.1, start_s = 0.0, duration_s = 1.5}]
    alpha_deg = []                         # stability-axis alpha, added to its trim value (0)
    beta_deg = [{kind = "reverse_trim", start_s = 1.225}]   # added to the trim sideslip
    [[failures]]
    surface = "rudder"                     # rudder (area), aileron or elevator (effectiveness)
    fraction = 0.5
    t_s = 1.0
    [controller]
    limiter = true
    failure_knowledge = "switch"           # switch | never | delayed | identified (on-line estimator)
    estimator = "filter_error"             # identified only: filter_error (default) | least_squares (baseline)
    failure_delay_s = 0.0
    terminal_cost = "none"                 # none (the paper) | dare (infinite-horizon cost-to-go, beyond it)
    law = "rh-lq"                          # rh-lq (the paper's) | lqr (fixed-gain LQ servo at trim, no LP) |
                                           #   "python:package.module:ClassName" (your own: docs/laws.md)
    linearization = "pointwise"            # rh-lq only: pointwise (the paper) | frozen-jacobian (A, B at trim,
                                           #   the affine term at the current state) | frozen (all at trim)
    [controller.weights]                   # any field of controller.settings.Weights
    q_p_s2 = 50.0
    [controller.params]                    # python: laws only: keyword arguments of the law's class
    gain = 2.0
    [plant]                                # optional: the aircraft both plants fly (aircraft.config)
    control_power = "stock"                # stock | corrected (S&L aileron/rudder tables per delta/20, /30 deg)
    trim = "turn"                          # turn | paper-weighted (derivatives of the paper's 6-deg trim)
    pitch_stiffness = "secant"             # secant | local | piecewise (M_alpha at the Cm kink, truth+design)
    gross_weight_lb = 20630.0              # omit for the default load
    cg_x_shift_in = 0.0                    # + aft, inches, within +/-20
    inertia_scale = [1.0, 1.0, 1.0]        # Ixx, Iyy, Izz multipliers, each within [0.5, 3]
    [plant.aero_scale]                     # coefficient-group multipliers within [0, 5]; groups:
    Clb = 1.0                              #   CYb CYdr CYda CYp CYr CLq Clb Clp Clr Clda Cldr Cma Cmde Cmq
                                           #   Cnb Cnp Cnr Cnda Cndr (tables scaled: aircraft.config)
    [plant.actuators]                      # elevator, aileron, rudder
    tau_s = [0.05, 0.05, 0.05]             # first-order time constants (s)
    position_limits_deg = [25.0, 21.5, 30.0]
    rate_limits_deg_s = [60.0, 80.0, 120.0]  # hardware rate limits (Stevens & Lewis F-16)
    rate_limits_on = true                  # false: the paper's idealized actuators
    [criteria]                             # optional: how the run is judged (harness.criteria)
    groups = ["paper", "general"]          # default both: the paper's claims, the general criteria
    disable = ["real_time_margin"]         # general criteria not judged (shown NOT EVALUATED)
    gate = true                            # false: a demonstration, its verdicts findings, never gating
    target_bank_deg = 72.0                 # a one-leg roll's target (default: where the prefiltered command goes)
    capture_time_s = 2.5                   # bank captured by this run time (s)
    roll_legs = [{target_bank_deg = -72.0, by_s = 3.0}, {target_bank_deg = 72.0}]  # or one per leg (by_s optional)
    min_damping = 0.19                     # any field of harness.criteria.Limits overrides its default

The paper's claims gate only in "paper" scenarios; the general criteria gate in "paper" and
"custom" ones (not real_time_margin, unless ``gate_real_time = true``); in "beyond the paper"
scenarios nothing gates (findings). ``claims = "roll"`` applies to the paper's roll from +72 deg
to -72 deg or its mirror image; on any other roll its claims are NOT EVALUATED, saying why.

    [sensors]                              # optional; absent = the paper's full-state feedback
    delay_steps = 1                        # transport delay (whole 10-ms steps) of every channel
    [sensors.q_rad_s]                      # channels: p_rad_s q_rad_s r_rad_s alpha_deg beta_deg
    noise_sigma = 0.0005                   #   theta_deg phi_deg de_deg da_deg dr_deg; sigma and bias in
    bias = 0.0                             #   the channel's unit; tau_s first-order lag (s); hold_steps
    tau_s = 0.0                            #   sample-and-hold period (steps); delay_steps overrides the
    hold_steps = 1                         #   table's (equations: aircraft/sensors.py)
    delay_steps = 1

    [atmosphere]                           # optional; absent = still air (the paper)
    turbulence = "milspec"                 # none | milspec | tustin (JSBSim FGWinds; the truth model
                                           #   flies an equivalent for milspec, none for tustin)
    severity = "moderate"                  # light | moderate | severe, or a MIL-F-8785C curve 1..7
    windspeed_20ft_fps = 0.0               # intensity below 2000 ft only (ft/s at 20 ft AGL)
    [[atmosphere.gusts]]                   # 1-cosine gusts, local frame, one at a time
    t_s = 1.0
    down_fps = -30.0                       # peak wind components north_fps, east_fps, down_fps
    ramp_s = 0.5                           #   (negative down = up-gust); rise, hold, decay (s)
    hold_s = 0.0
    decay_s = 0.5

seed: a non-negative integer (default 0) seeding the sensor noise (and turbulence); `vvroll fly
--seed N` overrides it. The controller, its integrators and the frozen-time analysis see the
measured state; the metrics judge the true state.

Element kinds: pulse (amplitude, start_s, duration_s), step (amplitude, start_s),
doublet (amplitude, start_s, duration_s: +amplitude for the first half, - for the second),
ramp (rate per s, start_s, end_s: grows then holds), table (points = [[t_s, value], ...],
linear, held outside), reverse_trim (start_s: steps the channel's trim value to its
negative, e.g. beta_0 -> -beta_0); roll_rate_rad_s only: bank_capture (target_bank_deg, start_s, rate
= 1.0: the pulse of at most rate rad/s sized through the roll prefilter so that its prefiltered command
reaches the bank; the leg's target is that bank); alpha_deg only: alpha_target (alpha_deg, start_s,
axes = "body" | "stability": a step to an absolute alpha; in body axes the step is the target less the
trim's alpha_body, in stability axes, fixed at the trim where alpha_stab = 0, the target itself; at
most one). `vvroll fly FILE --dry-run` says what each channel commands (the bank each roll leg
reaches, every bank_capture as sized) and flies nothing. A roll command's legs (runs of one sign of
the roll rate) are judged one by one (docs/criteria.md); roll_legs must give one target per leg.
Roll-rate amplitudes in rad/s, alpha/beta in deg.
Signs: positive roll rate is right wing down, so the paper's +72 -> -72 deg roll is a
negative roll-rate pulse (the paper quotes the 2.1 rad/s magnitude).

Limits (refused above them, with the number): a file of at most 1,000,000 bytes of UTF-8 TOML;
a name of at most 200 characters without control characters, with a letter or digit (the
name is a label; its output folder is harness.rundir.slug(name)); duration_s in [0.01, 60] s
(at least one controller step); at most 100 command elements per channel, 10,000 points per
table, 20 failures, 100 gusts; weights in [0, 1e9], the surface-increment weights r_* at least 1e-6.
"""

from __future__ import annotations

from harness.scenario.elements import ELEMENT_KEYS, Element
from harness.scenario.limits import (CHANNELS, CLAIM_SETS, GROUPS, MAX_ALPHA_DEG, MAX_BETA_DEG, MAX_DURATION_S,
                                     MAX_ELEMENTS_PER_CHANNEL, MAX_FAILURES, MAX_FILE_BYTES, MAX_GUSTS, MAX_NAME_CHARS,
                                     MAX_ROLL_RATE_RAD_S, MAX_TABLE_POINTS, MAX_WEIGHT, MIN_DURATION_S,
                                     MIN_INCREMENT_WEIGHT, PLANTS, ScenarioError, one_line, show)
from harness.scenario.loader import (BUILTIN_DIR, builtin_names, check_name, failure_knowledge_setting, from_dict,
                                     label_problem, load, read_toml, resolve, to_raw, tomllib)
from harness.scenario.model import ControllerChoice, Failure, Scenario
from harness.scenario.tables import GUST_KEYS, SENSOR_KEYS

__all__ = ["BUILTIN_DIR", "CHANNELS", "CLAIM_SETS", "ControllerChoice", "ELEMENT_KEYS", "Element", "Failure",
           "GROUPS", "GUST_KEYS", "MAX_ALPHA_DEG", "MAX_BETA_DEG", "MAX_DURATION_S", "MAX_ELEMENTS_PER_CHANNEL",
           "MAX_FAILURES", "MAX_FILE_BYTES", "MAX_GUSTS", "MAX_NAME_CHARS", "MAX_ROLL_RATE_RAD_S", "MAX_TABLE_POINTS",
           "MAX_WEIGHT", "MIN_DURATION_S", "MIN_INCREMENT_WEIGHT", "PLANTS", "SENSOR_KEYS", "Scenario",
           "ScenarioError", "builtin_names", "check_name", "failure_knowledge_setting", "from_dict", "label_problem", "load", "one_line", "read_toml", "resolve",
           "show", "to_raw", "tomllib"]
