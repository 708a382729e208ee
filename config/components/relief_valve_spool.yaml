# Single-stage pressure relief valve, spool type (chapter section 2.7, Eq. 2.61-2.74)
# and its test system (Fig. 52: flow source, volume, the valve; Eq. 2.61).
# The chapter gives no numbers for this valve: the values are typical of a
# direct-operated spool relief valve of nominal size 6 (marked "typical"), or the
# chapter's own general values where it gives them.

valve:
  spool_diameter: 8 mm            # typical NG6 direct-operated spool
  discharge_coefficient: 0.61     # chapter 2.1.1 / Fig. 33: Cd close to 0.6 (Wuest)
  jet_angle: 69 deg               # classical jet angle of a sharp spool edge (von Mises)
  spring_rate: 20 N/mm            # typical
  setting: 100 bar                # cracking pressure; fixes x0 = p A / kj (Eq. 2.72)
  max_opening: 2 mm               # typical spool stroke
  density: 880 kg/m^3             # the bench's oil (config/bench.yaml)
  smoothing: 1e4 Pa               # dp0 of Eq. 2.14, the chapter's recommended value
  damping: orifice                # the chapter's damping orifice, Eq. 2.68
  damping_orifice_diameter: 0.8 mm  # typical damping orifice
  damping_smoothing: 1e3 Pa       # dp0 of Eq. 2.14 for the damping orifice: smaller than
                                  # the main edge's so the spool settles within 0.1 N

test_circuit:
  bulk_modulus: 1.0 GPa           # the bench's effective Be (config/bench.yaml)
  volume: 0.5 l                   # typical test volume (hose and block)
  step_flow: 30 l/min             # Fig. 55: step of Qp - Qe; typical for the size
  step_time: 5 ms                 # Fig. 55 step time (typical)
  step_duration: 80 ms            # Fig. 56 run length
  ramp_start_flow: 0.5 l/min      # Fig. 57: the ramp starts from the valve settled here
                                  # (just cracked), so that no vibration is excited
  ramp_flow: 40 l/min             # Fig. 57: slow ramp for the static curve
  ramp_time: 4 s                  # Fig. 57 slow ramp length
  settings: [50 bar, 100 bar, 150 bar]   # Fig. 58: three settings
