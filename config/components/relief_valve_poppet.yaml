# Single-stage pressure relief valve, conical poppet (chapter Eq. 2.31, 2.37-2.41,
# 2.51-2.60), damped by a damping piston (Eq. 2.47-2.50, Fig. 48), optional impulse
# flange (Eq. 2.57-2.60). No numbers in the chapter: typical values, marked so.

valve:
  seat_diameter: 10 mm            # typical direct-operated poppet relief valve, NG10
  half_angle: 20 deg              # typical cone half-angle
  discharge_coefficient: 0.61     # chapter 2.1.1: Cd close to 0.6
  flange_factor: 0.0              # epsilon of Eq. 2.59: 0 = no impulse flange
  spring_rate: 100 N/mm           # typical
  setting: 100 bar                # cracking pressure; x0 = p pi d^2 / (4 km)
  max_opening: 3 mm               # typical lift limit
  density: 880 kg/m^3             # the bench's oil
  smoothing: 1e4 Pa               # dp0 of Eq. 2.14, the chapter's recommended value
  damping: piston                 # Fig. 48 damping piston
  damping_diameter: 8 mm          # typical damping piston
  damping_gap: 25 um              # typical radial clearance
  damping_length: 5 mm            # typical
  damping_eccentricity: 0 um      # centred (Eq. 2.48 with e = 0)
  viscosity: 26 mPa*s             # ISO VG 32 at 40 degC: 30 cSt x 880 kg/m^3 (typical)
  damping_smoothing: 1e3 Pa       # unused by the piston; kept for orifice damping

test_circuit:
  bulk_modulus: 1.0 GPa           # the bench's effective Be
  volume: 0.5 l                   # typical test volume
  step_flow: 30 l/min             # Fig. 55 flow step
  step_time: 5 ms                 # Fig. 55 step time (typical)
  step_duration: 150 ms           # Fig. 56 run length
  ramp_start_flow: 0.5 l/min      # Fig. 57: the ramp starts from the valve settled here
                                  # (just cracked), so that no vibration is excited
  ramp_flow: 40 l/min             # Fig. 57 slow ramp
  ramp_time: 4 s                  # Fig. 57 slow ramp length
  settings: [50 bar, 100 bar, 150 bar]   # Fig. 58 three settings
  flange_factors: [0.0, 0.5, 1.0]        # impulse flange comparison (Eq. 2.57-2.60)
