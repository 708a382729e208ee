# 4/3 proportional directional valve piloted by a proportional solenoid (chapter
# sections 2.12-2.14, Eq. 2.110-2.119) with a geometry for each control edge
# (Eq. 2.30-2.35; triangular grooves, Eq. 2.33, as the chapter proposes for
# proportional valves), and its test circuit: ideal supply, ports A and B into two
# volumes joined by a load orifice. The chapter gives no numbers for this valve:
# typical values of an NG6 direct-operated proportional valve, marked so.

solenoid:
  resistance: 10 ohm              # coil R (typical)
  inductance: 50 mH               # coil L: tau = L/R = 5 ms (typical)
  force_constant: 50 N/A          # Bp of Eq. 2.114 (typical)
  spool_mass: 0.1 kg              # spool and armature (typical)
  spring_rate: 25 N/mm            # total centring spring kj: 2 mm at 10 V (typical)
  damping_diameter: 8 mm          # damping piston of Eq. 2.116's kd (spool end, typical)
  damping_gap: 110 um             # radial clearance h (typical): damping ratio ~0.7
  damping_length: 3 mm            # gap length l (typical)
  viscosity: 26 mPa*s             # ISO VG 32 at 40 degC (typical)
  max_stroke: 2.5 mm              # spool stops at +-2.5 mm (typical)

valve:
  # Eq. 2.33 triangular grooves: about 40 l/min per edge at 17.5 bar and 2 mm; 0.2 mm
  # overlap on every edge (Eq. 2.111); typical of an NG6 proportional valve
  edge_PA: {shape: triangular, grooves: 4, angle: 40 deg, overlap: 0.2 mm}  # typical
  edge_PB: {shape: triangular, grooves: 4, angle: 40 deg, overlap: 0.2 mm}  # typical
  edge_AT: {shape: triangular, grooves: 4, angle: 40 deg, overlap: 0.2 mm}  # typical
  edge_BT: {shape: triangular, grooves: 4, angle: 40 deg, overlap: 0.2 mm}  # typical
  density: 880 kg/m^3             # the bench's oil
  smoothing: 1e4 Pa               # dp0 of Eq. 2.14, the chapter's value

test_circuit:
  bulk_modulus: 1.0 GPa           # the bench's effective Be
  supply_pressure: 100 bar        # ideal source (the bench's supply)
  volume_a: 0.1 l                 # port lines (typical)
  volume_b: 0.1 l                 # port lines (typical)
  load_k: 3.65 l/(min*bar^0.5)    # load orifice A <-> B: 20 l/min at 30 bar (typical)
  steps: [[0 ms, 0 V], [10 ms, 10 V], [60 ms, -5 V], [110 ms, 0 V]]   # input U(t)
  duration: 160 ms                # run length
