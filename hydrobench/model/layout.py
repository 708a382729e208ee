"""Index layout of the bench's parameter, state and output vectors.

The compiled kernels take flat float arrays; these names are the only place the
positions are defined. All values are SI (pressures absolute Pa).
"""

from __future__ import annotations

# --- parameter vector -------------------------------------------------------
BETA = 0          # effective bulk modulus, Pa
P_ATM = 1         # atmospheric pressure, Pa (abs)
P_TANK = 2        # tank pressure, Pa (abs)
P_MIN = 3         # lowest pressure a volume may reach, Pa (abs)
DP0 = 4           # orifice smoothing pressure of Eq. 2.14, Pa
SPOOL_ORDER = 5   # 1 or 2
SPOOL_TAU = 6     # s
SPOOL_OMEGA = 7   # rad/s
SPOOL_ZETA = 8    # -
ACTUATOR = 9      # 0 cylinder, 1 motor
AREA_A = 10       # m^2
AREA_B = 11       # m^2
STROKE = 12       # m
V0_A = 13         # m^3, dead volume of chamber A (with its hose)
V0_B = 14         # m^3
MASS = 15         # kg
LOAD = 16         # N, opposes extension
CYL_LEAK = 17     # m^3/(s Pa), internal leakage A -> B
FRICTION_MODEL = 18  # 0 Stribeck, 1 LuGre
FS = 19           # N
FC = 20           # N
VS = 21           # m/s
VISCOUS = 22      # N s/m
V_SGN = 23        # m/s, width of the smoothed sign
FC_PRESSURE = 24  # N/Pa, pressure dependence of the Coulomb force
SIGMA0 = 25       # N/m
SIGMA1 = 26       # N s/m
DISPLACEMENT = 27  # m^3/rad
INERTIA = 28      # kg m^2
ROT_VISCOUS = 29  # N m s/rad
LOAD_TORQUE = 30  # N m, opposes positive rotation
MOTOR_LEAK = 31   # m^3/(s Pa)
ETA_HM = 32       # -
LINE_V_A = 33     # m^3, motor line A volume
LINE_V_B = 34     # m^3
SUPPLY_MODE = 35  # 0 ideal, 1 fixed pump, 2 pressure controlled
P_SUPPLY = 36     # Pa (abs), ideal source / initial supply pressure
PUMP_FLOW = 37    # m^3/s, fixed pump delivery
LINE_V_S = 38     # m^3, supply line volume
PRV_CRACK = 39    # Pa (abs)
PRV_GAIN = 40     # m^3/(s Pa)
PC_SET = 41       # Pa (abs)
PC_GAIN = 42      # m^3/(s Pa) (first order) or m^3/(s^2 Pa) (integrator)
PC_TAU = 43       # s
PC_QMAX = 44      # m^3/s
PC_DYNAMICS = 45  # 0 first order, 1 integrator
DRIVE = 46        # 0 actuator driven by the valve, 1 ports held (valve test),
                  # 2 velocity imposed by the command (friction test)
P_A_FIXED = 47    # Pa abs, port A pressure of the valve test
P_B_FIXED = 48    # Pa abs
SPOOL_STUCK = 49  # 1: the spool stays where it is (fault injection)
N_PARAMS = 50

DRIVE_VALVE = 0
DRIVE_PORTS_HELD = 1
DRIVE_VELOCITY = 2

# --- state vector -----------------------------------------------------------
X = 0        # piston position m (or motor angle rad)
V = 1        # piston velocity m/s (or motor speed rad/s)
PA = 2       # chamber / line A pressure, Pa abs
PB = 3       # chamber / line B pressure, Pa abs
U = 4        # spool position, V
DU = 5       # spool velocity, V/s (second-order spool only)
Z = 6        # LuGre bristle deflection, m
PS = 7       # supply pressure, Pa abs
QPC = 8      # pressure-controlled pump delivery, m^3/s
N_DYN = 9    # states that feed back; the rest are running integrals
INT_QP = 9       # integral of the valve's P-port flow, m^3
INT_QT = 10      # integral of the valve's T-port flow, m^3
INT_LEAK = 11    # integral of the actuator's internal leakage A -> B, m^3
INT_COMP_A = 12  # integral of V_A/Be dpA (oil stored by compression), m^3
INT_COMP_B = 13  # integral of V_B/Be dpB, m^3
INT_COMP_S = 14  # integral of V_S/Be dpS, m^3
INT_PUMP = 15    # integral of the pump delivery, m^3
INT_PRV = 16     # integral of the relief-valve flow, m^3
INT_WORK = 17    # integral of the actuator's mechanical power, J
N_STATE = 18

# --- algebraic outputs of the last right-hand-side evaluation ----------------
OUT_QA = 0          # valve flow into line A, m^3/s
OUT_QB = 1          # valve flow into line B, m^3/s
OUT_QP = 2          # valve flow from the supply, m^3/s
OUT_QT = 3          # valve flow to the tank, m^3/s
OUT_FRICTION = 4    # friction force N (or viscous torque N m)
OUT_EFFORT = 5      # hydraulic force N (or torque N m) on the actuator
OUT_POWER = 6       # mechanical power W
OUT_PUMP = 7        # pump delivery m^3/s
OUT_PRV = 8         # relief-valve flow m^3/s
OUT_LEAK = 9        # internal leakage m^3/s
N_OUT = 10

STATE_NAMES = (
    "x", "v", "p_a", "p_b", "spool", "spool_rate", "bristle", "p_supply", "pump_flow",
    "int_qp", "int_qt", "int_leak", "int_comp_a", "int_comp_b", "int_comp_s", "int_pump",
    "int_prv", "work",
)
