# Single-stage pressure reducing valve (chapter section 2.8, Eq. 2.75-2.87) and its test
# system (Fig. 59): constant supply p1, secondary volume with a fixed orifice k1 and a
# consumer k2 switched by a directional valve (Qe2, the input of Fig. 62).
# The chapter gives no numbers: typical values, marked so.

valve:
  spool_diameter: 8 mm            # typical direct-operated reducing valve, NG6
  discharge_coefficient: 0.61     # chapter 2.1.1: Cd close to 0.6
  jet_angle: 69 deg               # classical jet angle of a sharp spool edge
  spring_rate: 10 N/mm            # typical
  setting: 40 bar                 # secondary set pressure; x0 = p A / kj (Eq. 2.84)
  max_opening: 1.5 mm             # typical
  density: 880 kg/m^3             # the bench's oil
  smoothing: 1e4 Pa               # dp0 of Eq. 2.14, the chapter's value
  damping: orifice                # Eq. 2.82
  damping_orifice_diameter: 0.8 mm  # typical
  damping_smoothing: 1e3 Pa       # dp0 of the damping orifice

test_circuit:
  bulk_modulus: 1.0 GPa           # the bench's effective Be
  volume: 0.2 l                   # typical secondary line
  supply_pressure: 100 bar        # p1, "an ideal constant pressure source" (chapter)
  supply_step: 150 bar            # Fig. 62: response to a supply change (typical)
  load_k1: 1.58 l/(min*bar^0.5)   # Qe1 = k1 sqrt(p2): 10 l/min at 40 bar (typical)
  consumer_k2: 1.58 l/(min*bar^0.5)  # Qe2 = k2 sqrt(p2) when switched on: 10 l/min at 40 bar
  k2_on: 100 ms                   # Fig. 62 input times (typical)
  k2_off: 200 ms                  # Fig. 62 input times (typical)
  supply_step_time: 300 ms        # Fig. 62 input times (typical)
  duration: 400 ms                # Fig. 62 run length
