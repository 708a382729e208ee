# Bladder accumulator with polytropic gas (chapter section 2.15, Eq. 2.120-2.124) on a
# pump line with a relief valve and a consumer: charged by the pump, then discharged
# into the consumer. The chapter gives the range of kappa (1.0 isothermal .. 1.4
# adiabatic); the rest are typical datasheet values, marked so.

accumulator:
  volume: 1 l                     # nominal (gas) volume of a small bladder accumulator
  precharge: 50 bar               # gauge, typical 0.5 x working pressure (datasheet rule)
  kappa: 1.4                      # chapter: adiabatic change of state, kappa = 1.4
  port_diameter: 10 mm            # typical port bore of a 1 l accumulator
  flow_coefficient: 0.7           # Cq of Eq. 2.120 (typical port and poppet)
  density: 880 kg/m^3             # the bench's oil
  atmospheric_pressure: 1.01325 bar   # absolute; the gas law of Eq. 2.123 is absolute
  smoothing: 1e4 Pa               # dp0 of Eq. 2.14, the chapter's value

test_circuit:
  bulk_modulus: 1.0 GPa           # the bench's effective Be
  line_volume: 0.2 l              # pump line (typical)
  pump_flow: 10 l/min             # fixed pump (typical)
  relief_cracking: 150 bar        # pump relief valve (typical)
  relief_full_flow: 160 bar       # passes the whole pump flow here (linear, as supply.py)
  consumer_k: 2 l/(min*bar^0.5)   # consumer orifice: 20 l/min at 100 bar (typical)
  charge_until: 5 s               # pump on, consumer shut, until here ...
  duration: 10 s                  # ... then pump off and consumer open
  kappas: [1.0, 1.2, 1.4]         # chapter: kappa from 1.0 to 1.4
