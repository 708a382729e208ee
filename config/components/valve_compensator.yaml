# Compensator spool of a pressure-compensated (load-sensing) proportional valve, one
# upstream of each metering edge P->A, P->B (hydrobench.model.compensator): the chapter's
# 2-way flow control valve's compensator (section 2.9, Eq. 2.88-2.100) with the valve's
# metering edge as its measuring throttle. The chapter gives no numbers: typical values
# of an NG6 load-sensing section, marked so.

valve:
  compensator_diameter: 8 mm      # typical compensator spool, NG6 section
  discharge_coefficient: 0.61     # chapter 2.1.1: Cd close to 0.6
  jet_angle: 69 deg               # classical jet angle of a sharp spool edge
  spring_rate: 5 N/mm             # typical soft compensator spring
  setting: 10 bar                 # drop held over the metering edge at x = 0 (typical LS)
  max_opening: 2 mm               # typical: kx at x_max about 4 K10 of the course valve
  density: 880 kg/m^3             # the bench's oil
  smoothing: 1e4 Pa               # dp0 of Eq. 2.14, the chapter's value
  damping: orifice                # Eq. 2.94
  damping_orifice_diameter: 0.3 mm  # typical
  damping_smoothing: 1e3 Pa       # dp0 of the damping orifice
