# Three-way flow control valve (chapter section 2.10, Eq. 2.101-2.104) and its test
# system (Fig. 69): ideal pump flow Qp into the pump line p1, the main throttle At to the
# outlet volume p2 with a variable load orifice k1, the compensator bypassing to tank.
# The chapter gives no numbers: typical values, marked so.

valve:
  compensator_diameter: 10 mm     # typical compensator spool, NG6
  discharge_coefficient: 0.61     # chapter 2.1.1: Cd close to 0.6
  jet_angle: 69 deg               # classical jet angle of a sharp spool edge
  spring_rate: 4 N/mm             # typical
  setting: 10 bar                 # set pressure drop p1 - p2 (typical)
  max_opening: 3 mm               # typical
  density: 880 kg/m^3             # the bench's oil
  smoothing: 1e4 Pa               # dp0 of Eq. 2.14, the chapter's value
  damping: orifice                # as the relief valve of Eq. 2.73
  damping_orifice_diameter: 0.8 mm  # typical
  damping_smoothing: 1e3 Pa       # dp0 of the damping orifice
  throttle_area: 6 mm^2           # main throttle At (typical setting)

test_circuit:
  bulk_modulus: 1.0 GPa           # the bench's effective Be
  pump_volume: 0.2 l              # V of Eq. 2.104 (typical)
  load_volume: 0.2 l              # V of Eq. 2.75 (typical)
  pump_flow: 40 l/min             # Qp, ideal flow source (chapter)
  throttle_areas: [2 mm^2, 4 mm^2, 6 mm^2, 8 mm^2]   # Fig. 70: several At
  sweep_p2_low: 1 bar             # Fig. 70: k1 swept so that p2 rises from this ...
  sweep_p2_high: 120 bar          # ... to this at the nominal flow (k1 = Qn / sqrt(p2))
  ramp_time: 4 s                  # slow sweep, static chart
