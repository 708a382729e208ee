# Counterbalance valve with pilot ratio (chapter section 2.11, Eq. 2.105-2.109) and two
# test circuits: the valve with its ports held (opening against pilot pressure) and a
# vertical cylinder whose load the valve holds and lowers (Fig. 71, left).
# The chapter gives only the range of pilot ratios (Fig. 72); the rest are typical
# values, marked so.

valve:
  seat_diameter: 8 mm             # typical CBV cartridge, size 10
  poppet_diameter: 10 mm          # A1 = pi (D^2 - d^2)/4 = 28.3 mm^2 (typical)
  half_angle: 15 deg              # typical poppet cone
  discharge_coefficient: 0.61     # chapter 2.1.1: Cd close to 0.6
  pilot_ratio: 4                  # A3 / A1; chapter Fig. 72: 1.25 .. 12; 4:1 a usual choice
  spring_rate: 300 N/mm           # typical; must exceed the negative hydraulic spring
                                  # (1 + 2 Cd) pi d sin cos (p1 - p2) = 175 N/mm at 130 bar
  setting: 130 bar                # typical: 1.3 x the load-holding pressure
  max_opening: 1 mm               # typical
  density: 880 kg/m^3             # the bench's oil
  smoothing: 1e4 Pa               # dp0 of Eq. 2.14, the chapter's value
  damping: orifice                # Eq. 2.106
  damping_orifice_diameter: 0.5 mm  # typical
  damping_smoothing: 1e3 Pa       # dp0 of the damping orifice
  check_k: 17.9 l/(min*bar^0.5)   # free-flow check valve: 40 l/min at 5 bar (typical)

test_circuit:
  bulk_modulus: 1.0 GPa           # the bench's effective Be
  held_load_pressure: 100 bar     # opening test: p1 held (typical)
  held_back_pressure: 0 bar       # opening test: p2 held at tank
  pilot_max: 20 bar               # opening test: pilot ramp 0 -> this ...
  pilot_ramp_time: 2 s            # ... over this time (quasi-static)
  bore: 40 mm                     # load test: the bench's cylinder (config/bench.yaml)
  stroke: 500 mm                  # typical
  dead_volume: 0.1 l              # cylinder chamber and hose to the valve (typical)
  mass: 1200 kg                   # load: p1 = m g / A = 93.7 bar holding (typical)
  viscous: 20000 N*s/m            # typical seal and guide friction of a loaded boom
  initial_position: 400 mm        # piston start, away from both stops (typical)
  lowering_pilot: 12 bar          # load test: pilot pressure while lowering (typical)
  hold_until: 1 s                 # load test: pilot 0 (holding) until here
  pilot_rise: 0.5 s               # ramp to lowering_pilot
  lower_until: 2.5 s              # pilot held until here, then ramped back to 0
  duration: 4 s                   # hold, lower and hold again
