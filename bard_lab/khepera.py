"""The Khepera I's facts, in one place, each with its source.

Every number the kit uses about the robot lives here; nothing else defines one.
Sources are quoted from the project's fact sheet (``KHEPERA.md``, compiled from the
K-Team FAQ, K-Team's kMatlab, the Khepera Simulator, RoadNarrows Fusion, KiKS and others).

Units and conventions, stated once:

- lengths in millimetres (``_mm``), angles in degrees (``_deg``), time in seconds (``_s``);
- robot frame: x forward, y to the left, angles counter-clockwise from forward;
- speeds in Khepera *speed units* (``_units``): 1 unit = 1 encoder pulse per 10 ms = 8 mm/s;
- positions in encoder *pulses*: 1 pulse = 0.08 mm.

Example:
    >>> from bard_lab import khepera
    >>> khepera.SPEED_UNIT_MM_S * 10      # speed 10 in mm/s
    80.0
    >>> khepera.SENSOR_NAMES[0]
    'left 90'
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from numbers import Real

# --- Body and drive ----------------------------------------------------------------------
#: Body diameter, Khepera I (owiki; Khepera Simulator ROBOT_DIAMETER 55.0).
DIAMETER_MM = 55.0
RADIUS_MM = DIAMETER_MM / 2
#: Body height (owiki; RoadNarrows KheBaseHeight).
HEIGHT_MM = 30.0
#: Mass, Khepera I: about 70 g (UNCONFIRMED in the fact sheet; Khepera II is 80 g).
MASS_G = 70.0
#: Distance between the wheels. Sources give 50-56 mm; 53 mm (KiKS) matches kRobot's
#: 1035 pulses per 180 degree spin (derived b = 2*1035*0.08/pi = 52.7 mm).
WHEEL_BASE_MM = 53.0
#: Distance per encoder pulse: 0.08 mm (kRobot, Pyro, RoadNarrows); 1/12 mm elsewhere.
MM_PER_PULSE = 0.08
#: 1 speed unit = 1 pulse / 10 ms = 8 mm/s (Khepera Simulator manual quoting K-Team).
SPEED_UNIT_MM_S = 8.0
#: Speed limit of the D command, +-127 units (RoadNarrows KheSpeedPp10msMax).
MAX_SPEED_UNITS = 127
#: PWM limit of the P command, +-255 (kMatlab kSetPWM).
MAX_PWM = 255
#: Position counters are signed 32-bit (RoadNarrows KheOdometerTickMin = -(2**31)).
COUNTER_MIN = -(2**31)
COUNTER_MAX = 2**31 - 1
#: C (move to position) targets are limited to +-(2**23 - 2) pulses (RoadNarrows KhePosTickMax).
POSITION_TARGET_MAX = 2**23 - 2
#: One J acceleration unit = (1/256 pulse / 10 ms) per 10 ms = 3.125 mm/s^2 (KiKS).
ACCEL_UNIT_MM_S2 = 3.125
#: Default J profile: max speed 20 units, acceleration 64 units per wheel (kMatlab, KiKS).
DEFAULT_PROFILE = (20, 64, 20, 64)
#: The on-board motion controller's period: 10 ms. Derived from the units the robot works in
#: (fact sheet 1.3 and 2.1): a speed unit is one pulse per 10 ms (K-Team text quoted by the
#: Khepera Simulator manual) and a J acceleration unit is (1/256 pulse / 10 ms) per 10 ms (the
#: Khepera Simulator's MAX_ACCEL comment; KiKS), so the profile changes speed once every 10 ms.
#: That the firmware's control loop runs at exactly this period is UNCONFIRMED (the manual's
#: motor-control section could not be read).
CONTROL_PERIOD_S = 0.010
#: Default PID gains: speed (A) 3800, 800, 100; position (F) 3000, 20, 4000 (kMatlab).
DEFAULT_SPEED_PID = (3800, 800, 100)
DEFAULT_POSITION_PID = (3000, 20, 4000)
#: Two user LEDs, 0 and 1 (RoadNarrows KheLedMax = 1).
LED_COUNT = 2
#: Six 10-bit A/D channels (RoadNarrows); values 0..1023.
ADC_CHANNELS = 6
#: Extension-bus relative addresses 0..63 (RoadNarrows KheExtBusAddrMax).
EXT_BUS_ADDR_MAX = 63

# --- Limits of the serial commands' arguments and replies -----------------------------------
#: PID gains for A and F: K-Team's defaults are at most 4000 (kMatlab); 16-bit positive assumed
#: (UNCONFIRMED).
PID_GAIN_MAX = 32767
#: J acceleration argument: one byte assumed (kMatlab/KiKS default 64, kRobot 35; UNCONFIRMED).
PROFILE_ACCEL_MAX = 255
#: L action: 0 = off, 1 = on, 2 = toggle (kMatlab kLED; Webots tcpip.c).
LED_TOGGLE = 2
#: Turret ids 0..31 (RoadNarrows KheTidDict: 0-23 K-Team, 24-31 users).
TURRET_ID_MAX = 31
#: One byte on the extension bus (R reply, W data).
BYTE_MAX = 255
#: Measured speeds (E) and controller errors (K): a signed 16-bit register is assumed
#: (UNCONFIRMED).
INT16_MIN, INT16_MAX = -(2**15), 2**15 - 1
#: Longest command or reply line either side accepts (the longest real one is N's, 45 chars).
MAX_LINE_CHARS = 128

# --- Sensors -----------------------------------------------------------------------------
SENSOR_COUNT = 8
#: 10-bit readings (Khepera Simulator manual): 0 = nothing in view, 1023 = very close.
SENSOR_MAX = 1023
#: K-Team order of the N and O replies: from the left side, clockwise, to the back-left.
SENSOR_NAMES = (
    "left 90", "left 45", "front-left", "front-right",
    "right 45", "right 90", "back-right", "back-left",
)
#: Sensor indices by role: the side sensors a wall follower reads, the diagonal ones that see
#: a wall coming up ahead on that side, the two front sensors, the two rear ones.
LEFT_SIDE = 0
LEFT_DIAGONAL = 1
FRONT_LEFT = 2
FRONT_RIGHT = 3
RIGHT_DIAGONAL = 4
RIGHT_SIDE = 5
BACK_RIGHT = 6
BACK_LEFT = 7
#: Encoder pulses per second for one speed unit (1 unit = 1 pulse per 10 ms).
PULSES_PER_S_PER_UNIT = 100
#: The proximity sensors are refreshed every 20 ms (KiKS, quoting the Khepera manual).
IR_REFRESH_S = 0.020
#: Ambient (O) readings in the dark: about 500; low values mean bright
#: (Khepera Simulator manual; kRobot; KiKS dark baseline 470 + U(0, 20)).
AMBIENT_DARK = 500


@dataclass(frozen=True)
class SensorPose:
    """Where a proximity sensor sits on the body: ``x_mm`` forward, ``y_mm`` left, ``angle_deg``
    counter-clockwise from forward."""

    x_mm: float
    y_mm: float
    angle_deg: float


#: Sensor poses: the Khepera Simulator's table (O. Michel; FenFM/autonomous_robot robot.c,
#: CreateRobot), chosen because it is a Khepera I model that keeps K-Team's 90/45/0-degree
#: names, and its positions lie on the 55 mm body, unlike Player's 10 mm-inset side sensors.
SENSOR_POSES = (
    SensorPose(9.5, 23.0, 90.0),
    SensorPose(18.0, 17.5, 45.0),
    SensorPose(24.5, 5.5, 0.0),
    SensorPose(24.5, -5.5, 0.0),
    SensorPose(18.0, -17.5, -45.0),
    SensorPose(9.5, -23.0, -90.0),
    SensorPose(-23.0, -9.5, 180.0),
    SensorPose(-23.0, 9.5, 180.0),
)

# --- Serial link -------------------------------------------------------------------------
#: Khepera framing: 8 data bits, no parity, 2 stop bits, no flow control (K-Team FAQ).
BYTESIZE = 8
PARITY = "N"
STOPBITS = 2
#: Bits on the line per character at 8N2: 1 start + 8 data + 2 stop (KiKS link-time model).
BITS_PER_CHAR = 11
#: Baud rates a Khepera I accepts (Khepera Simulator serial_configure); Khepera II adds more.
BAUD_RATES_KHEPERA_I = (9600, 19200, 38400)
BAUD_RATES_KHEPERA_II = (9600, 19200, 38400, 57600, 115200)
DEFAULT_BAUD = 9600
#: What the virtual Khepera answers to B (BIOS, protocol). A real Khepera I with ROM 5.01 answers
#: b,5.02,5.01 (K-Team FAQ); the virtual robot reports the same protocol version so clients treat
#: it alike, and marks itself with BIOS "0.00" (like Webots' "0,0 means simulation").
REAL_VERSION_EXAMPLE = ("5.02", "5.01")
VIRTUAL_VERSION = ("0.00", "5.01")


def _finite_number(value: object, what: str) -> float:
    """``value`` as a float; ValueError naming ``what`` unless it is a finite real number."""
    if isinstance(value, bool) or not isinstance(value, Real):
        raise ValueError(f"{what} must be a number, got {value!r} ({type(value).__name__})")
    number = float(value)
    if not math.isfinite(number):
        raise ValueError(f"{what} must be finite, got {value!r}")
    return number


def mm_to_pulses(distance_mm: float) -> int:
    """Encoder pulses for a distance, rounded to the nearest pulse (halves to even, as
    ``round``). ValueError unless ``distance_mm`` is a finite number.

    Example: ``mm_to_pulses(80.0) == 1000``.
    """
    return round(_finite_number(distance_mm, "distance_mm") / MM_PER_PULSE)


def pulses_to_mm(pulses: float) -> float:
    """Millimetres for a number of encoder pulses (negative: backwards), as a float.

    ``pulses`` is any finite real number (an int from ``wheel_counts``, a numpy integer, a
    float); a bool, a string, None, nan or an infinity raises ValueError naming it.

    Example:
        >>> pulses_to_mm(1000), pulses_to_mm(-25)
        (80.0, -2.0)
    """
    return _finite_number(pulses, "pulses") * MM_PER_PULSE


def units_to_mm_s(speed_units: float) -> float:
    """mm/s for a speed in Khepera units. Example: ``units_to_mm_s(10) == 80.0``."""
    return speed_units * SPEED_UNIT_MM_S


def line_time_s(n_chars: int, baud: int) -> float:
    """Seconds to send ``n_chars`` characters at ``baud`` (8N2); 11 chars at 9600 -> 0.0126."""
    if baud <= 0:
        return 0.0
    return n_chars * BITS_PER_CHAR / baud
