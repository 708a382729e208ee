# Mapping of a PLC/oscilloscope scope export (TwinCAT-Scope-like CSV):
#   several header lines, then a names row and a units row, then the data;
#   semicolon-separated, decimal comma, one time column in front of every signal
#   ("Time;MAIN.fPressureA;Time;MAIN.fPressureB;..."), times in ms, channels of
#   different lengths (a slower channel ends early: its cells are left empty).
# Everything under csv: would be detected; it is written out here as documentation.
format: csv
actuator: cylinder
atmospheric_pressure: 1.01325 bar      # added to the gauge pressures below

csv:
  delimiter: ';'
  decimal: ','
time:
  layout: pairs                        # each value column follows its own time column
  unit: ms
  offset: 0 s

signals:
  p_a:
    column: MAIN.fPressureA
    unit: bar
    pressure: gauge
  p_b:
    column: MAIN.fPressureB
    unit: bar
    pressure: gauge
  p_supply:
    column: MAIN.fPressureP
    unit: bar
    pressure: gauge
  position:
    column: MAIN.fPosition
    unit: mm
  command:
    # The valve amplifier takes 5 V at neutral and 0 V at full opening (P->A);
    # the bench command is 0 V at neutral and +10 V at full opening.
    column: MAIN.fValveCmd
    unit: V
    scale: {from: [5 V, 0 V], to: [0 V, 10 V]}

ignore: [MAIN.nState]                  # recorded but not a bench signal
