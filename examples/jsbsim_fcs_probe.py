"""JSBSim's own F-16 FCS as a baseline: the experiment docs/laws.md quotes (issue 22).

The stock aircraft/f16 of the installed jsbsim wheel (its own fly-by-wire, not vvroll's direct-surface
variant) at 10,000 ft, M 0.7: FGTrim's turn trim (mode 5) at 0, 30, 60 and +/-72 deg of bank, then a
full left roll stick for 1.5 s from the level trim. Run: OPENBLAS_NUM_THREADS=1 python examples/jsbsim_fcs_probe.py
"""
import xml.etree.ElementTree as ET

import jsbsim

root = str(jsbsim.get_default_root_dir())
x = ET.parse(root + "/aircraft/f16/f16.xml").getroot()
fcs = x.find("flight_control")
print("FCS channels:", [c.get("name") for c in fcs.findall("channel")])


def run(phi_deg, mode=5):
    fdm = jsbsim.FGFDMExec(root); fdm.set_debug_level(0)
    fdm.load_model("f16"); fdm.set_dt(1/120)
    fdm["ic/h-sl-ft"] = 10000; fdm["ic/mach"] = 0.7; fdm["ic/phi-deg"] = phi_deg; fdm["ic/gamma-deg"] = 0
    fdm["gear/gear-cmd-norm"] = 0; fdm["propulsion/set-running"] = -1
    fdm.run_ic()
    try:
        fdm["simulation/do_simple_trim"] = mode
        ok = True
    except Exception as e:
        ok = f"{type(e).__name__}: {e}"
    return fdm, ok


for phi in (0, 30, 60, 72, -72):
    fdm, ok = run(phi)
    print(f"trim mode 5 phi {phi:+4d}: {ok}; nz {fdm['accelerations/Nz']:.2f} g alpha {fdm['aero/alpha-deg']:.2f} "
          f"elev-cmd {fdm['fcs/elevator-cmd-norm']:.3f} ail-cmd {fdm['fcs/aileron-cmd-norm']:.3f} "
          f"rud-cmd {fdm['fcs/rudder-cmd-norm']:.3f} pitch-trim {fdm['fcs/pitch-trim-cmd-norm']:.3f}")
# level trim then a full roll stick: what roll rate does the FCS give, and how fast do surfaces move
fdm, ok = run(0, 1)
print("level trim:", ok, "alpha", round(fdm["aero/alpha-deg"], 2))
p_max = 0; t = 0
for k in range(int(3 * 120)):
    fdm["fcs/aileron-cmd-norm"] = -1.0 if k * (1/120) < 1.5 else 0.0
    fdm.run()
    p_max = min(p_max, fdm["velocities/p-rad_sec"])
    if k % 30 == 0:
        print(f"t {k/120:.2f} p {fdm['velocities/p-rad_sec']:+.3f} rad/s phi {fdm['attitude/phi-deg']:+7.1f} "
              f"ail-pos {fdm['fcs/aileron-pos-rad']:+.3f} rad nz {fdm['accelerations/Nz']:.2f}")
print("peak roll rate, full left stick (stock FCS, level 1 g):", round(p_max, 3), "rad/s")
