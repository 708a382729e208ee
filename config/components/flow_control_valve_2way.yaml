# Two-way flow control valve with pressure compensator (chapter section 2.9,
# Eq. 2.88-2.100) and its test system (Fig. 63): constant supply ps, the valve, the
# outlet volume with a variable load orifice k1 and a consumer k2 (Eq. 2.75-2.76).
# The chapter gives no numbers: typical values, marked so.

valve:
  compensator_diameter: 6 mm      # typical compensator spool, NG6
  discharge_coefficient: 0.61     # chapter 2.1.1: Cd close to 0.6
  jet_angle: 69 deg               # classical jet angle of a sharp spool edge
  spring_rate: 2 N/mm             # typical soft compensator spring
  setting: 8 bar                  # compensator pressure drop p1 - p2 at x = 0 (typical)
  max_opening: 2 mm               # typical
  density: 880 kg/m^3             # the bench's oil
  smoothing: 1e4 Pa               # dp0 of Eq. 2.14, the chapter's value
  damping: orifice                # Eq. 2.94
  damping_orifice_diameter: 0.6 mm  # typical
  damping_smoothing: 1e3 Pa       # dp0 of the damping orifice
  throttle_area: 4 mm^2           # main (measuring) throttle At (typical setting)

test_circuit:
  bulk_modulus: 1.0 GPa           # the bench's effective Be
  volume: 0.1 l                   # typical outlet line
  supply_pressure: 100 bar        # ps, "constant" (chapter)
  throttle_areas: [2 mm^2, 4 mm^2, 6 mm^2, 8 mm^2]   # Fig. 66: several At
  sweep_p2_high: 98 bar           # Fig. 66: k1 opened from 0, then swept so that p2 falls
                                  # from this ...
  sweep_p2_low: 0.5 bar           # ... to this at the nominal flow (k1 = Qn / sqrt(p2))
  ramp_time: 4 s                  # slow sweep, static chart
  step_k1: 0.75 l/(min*bar^0.5)   # Fig. 67: load orifice (p2 near 55 bar at At = 4 mm^2)
  step_k2: 0.75 l/(min*bar^0.5)   # Fig. 67: consumer switched on stepwise
  step_time: 20 ms                # Fig. 67 step time (typical)
  step_duration: 120 ms           # Fig. 67 run length (typical)
