# A restriction given by a manufacturer's table instead of a formula: a Q(dp) curve
# (e.g. a filter's or a check valve's pressure-drop chart) and a Kv(opening) table
# (e.g. a ball valve), each in a test volume fed by a flow ramp.
# Typical datasheet numbers, marked so.

restriction:
  # typical pressure-drop chart of a return filter (datasheet-style points)
  flow_table: [[0.5 bar, 10 l/min], [1.5 bar, 20 l/min], [3 bar, 30 l/min], [5 bar, 40 l/min]]  # typical
  # typical ball valve, equal-percentage-like Kv(opening)
  kv_table: [[0 %, 0 m^3/h], [25 %, 0.3 m^3/h], [50 %, 1.2 m^3/h], [75 %, 3 m^3/h], [100 %, 5 m^3/h]]  # typical
  density: 880 kg/m^3             # the bench's oil
  smoothing: 1e4 Pa               # dp0 of Eq. 2.14, the chapter's value

test_circuit:
  bulk_modulus: 1.0 GPa           # the bench's effective Be
  volume: 0.1 l                   # typical
  ramp_flow: 50 l/min             # flow ramp 0 -> this ...
  ramp_time: 2 s                  # ... over this time (quasi-static)
  kv_opening: 50 %                # opening of the Kv restriction in the ramp test
