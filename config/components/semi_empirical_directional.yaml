# Semi-empirical proportional directional valve (chapter section 2.16.2, Eq. 2.127-2.129):
# the chapter's example valve, and the same test circuit as proportional_valve.yaml.

valve:
  nominal_flow: 24 l/min          # chapter example: QN at full opening ...
  nominal_pressure_drop: 35 bar   # ... at this pressure drop (Fig. 86) ...
  nominal_voltage: 10 V           # ... and this signal: Cv = 2.138e-8 (Eq. 2.129)
  phase_lag_frequency: 200 Hz     # chapter example, Fig. 87: f(-45 deg), tau = 7.96e-4 s
  density: 880 kg/m^3             # the bench's oil (only for the orifice smoothing)
  smoothing: 1e4 Pa               # dp0 of Eq. 2.14, the chapter's value

test_circuit:
  bulk_modulus: 1.0 GPa           # the bench's effective Be
  supply_pressure: 100 bar        # ideal source (the bench's supply)
  volume_a: 0.1 l                 # port lines (typical)
  volume_b: 0.1 l                 # port lines (typical)
  load_k: 3.65 l/(min*bar^0.5)    # load orifice A <-> B: 20 l/min at 30 bar (typical)
  steps: [[0 ms, 0 V], [10 ms, 10 V], [60 ms, -5 V], [110 ms, 0 V]]   # input U(t)
  duration: 160 ms                # run length
