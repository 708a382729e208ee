# Semi-empirical pressure relief valve (chapter sections 2.16.3-2.16.5, Eq. 2.131-2.135)
# and its test system (flow source, volume, the valve; as Fig. 52 / Eq. 2.61).
# C1 and C2 are identified on loading from the chapter's two measured points (Fig. 91);
# Cdyna is a typical value (the chapter gives none), marked so.

valve:
  reference_pressure: 80 bar      # pref of the chapter's example (Fig. 91)
  points: [[90 bar, 10 l/min], [105 bar, 40 l/min]]   # chapter example, Fig. 91
  cdyna: 1e11                     # Pa^1.5 s^2/m^3; typical: K settles in
                                  # Cdyna / (C1 + C2 p1) ~ 5 ms at 90 bar
  max_k: 5.5 l/(min*bar^0.5)      # fully open: 60 l/min at 120 bar (typical)

test_circuit:
  bulk_modulus: 1.0 GPa           # the bench's effective Be
  volume: 0.5 l                   # typical test volume
  initial_flow: 10 l/min          # settled at the first point before the step
  step_flow: 30 l/min             # flow step (typical)
  step_time: 5 ms                 # step time (typical)
  duration: 100 ms                # run length
