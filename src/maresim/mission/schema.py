"""The records of a mission file: where the vehicle starts, the water, the plant's truth and the legs.

One frozen record per table of the file (see ``docs/missions.md``). Unknown keys are refused. The
records only check what the types and fixed bounds can say; the rules that need the vehicle (its
rated depth and top speed) or look across fields (a line of zero length, ``arrived`` on a circle leg)
are checked by :mod:`maresim.mission.loading`.

Units: metres, seconds, m/s and rad/s; angles a person types are in degrees and say so (``_deg``).
Positions are in the NED earth frame (x north, y east, z depth); velocities of the vehicle are
relative to the water, in the body frame.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal, Union

from pydantic import AfterValidator, BeforeValidator, Discriminator, Field, Tag

from ..control.vertical_modes import VERTICAL, VERTICAL_MODES  # noqa: F401  (VERTICAL_MODES re-exported)
from ..guidance.registry import HORIZONTAL, HORIZONTAL_MODES  # noqa: F401  (HORIZONTAL_MODES re-exported)
from ..navigation.contract import RANGE_TUNING_DEFAULTS
from ..navigation.registry import DEFAULT_ESTIMATOR, DEFAULT_RANGE_ESTIMATOR, ESTIMATOR_NAMES
from ..sensing.records import (  # noqa: F401  (records of the mission file, owned by the sensors)
    AttitudeSensor, DepthSensor, NonNegative, OutageFault, Positioning, Probability, RateSensor, Sensors,
    VelocitySensor,
)
from ..sensing.lbl import LblPositioning
from ..sensing.usbl import UsblPositioning
from ..model.waves import Waves  # noqa: F401  ([waves], owned by the sea's module)
from ..validation import Flag, Positive, Real, Text, Vector2, Vector3
from ..validation import not_blank as _not_blank
from ..validation import record as _record


def _whole_number(value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError("must be a whole number")
    return value


def _folder_name(value: str) -> str:
    from ..output_folder import NAME_MAX

    _not_blank(value)
    if "/" in value or "\\" in value or value.strip() in (".", ".."):
        raise ValueError("must not contain '/' or '\\' nor be '.' or '..' (it names the output folder)")
    unprintable = next((character for character in value if not character.isprintable()), None)
    if unprintable is not None:  # a NUL cannot name a folder; escapes and newlines would reach the terminal
        raise ValueError(f"must not contain control or other unprintable characters (it names the output "
                         f"folder): {unprintable!r} at position {value.index(unprintable)}")
    size = len(value.encode("utf-8"))
    if size > NAME_MAX:
        raise ValueError(f"must be at most {NAME_MAX} bytes of UTF-8 (it names the output folder): {size} bytes")
    return value


#: An integer (TOML integer); booleans and floats are refused.
WholeNumber = Annotated[int, BeforeValidator(_whole_number)]

@_record
class Start:
    """The state at t = 0: position (x north, y east, z depth; m), attitude (deg), velocity (m/s)."""

    position: Vector3
    attitude_deg: Vector3
    velocity: Vector3 = (0.0, 0.0, 0.0)


@_record
class CurrentVariation:
    """A slowly varying current: speed and direction each a first-order Gauss-Markov process about the
    mean, with stationary standard deviations ``speed_sigma`` (m/s) and ``direction_sigma_deg`` and
    correlation time ``time_constant`` (s)."""

    speed_sigma: Annotated[Real, Field(ge=0.0)]
    direction_sigma_deg: Annotated[Real, Field(ge=0.0)]
    time_constant: Positive


@_record
class Current:
    """The ocean current, earth frame (north, east, down; m/s): constant, or varying about ``velocity``."""

    velocity: Vector3
    variation: CurrentVariation | None = None


@_record
class Scale:
    """Relative factors on groups of the plant's parameters (1 = as in the vehicle file).

    The fields are the groups of :data:`maresim.model.perturbation.SCALE_GROUPS`, in that order.

    ``thrust`` multiplies the force every thruster delivers; it is applied by the runner, not by
    :func:`maresim.model.perturbation.scaled_vehicle`.
    """

    mass: Positive = 1.0
    inertia: Positive = 1.0
    added_mass: Positive = 1.0
    linear_damping: Positive = 1.0
    quadratic_damping: Positive = 1.0
    lift: Positive = 1.0
    buoyancy: Positive = 1.0
    thrust: Positive = 1.0


@_record
class Plant:
    """The water's truth: its own vehicle file (default: the mission's) and scale factors on top."""

    vehicle: Text | None = None
    scale: Scale = Scale()


# --- the parts of a leg: one record per mode, declared with the mode (the registries) -----------------

#: The vertical part of a leg, told apart by its ``mode`` (maresim.control.vertical_modes).
Vertical = Annotated[Union[tuple(mode.record for mode in VERTICAL)], Field(discriminator="mode")]
#: The horizontal part of a leg, told apart by its ``mode`` (maresim.guidance.registry).
Horizontal = Annotated[Union[tuple(mode.record for mode in HORIZONTAL)], Field(discriminator="mode")]
# The records by their names, as this module has always offered them.
globals().update({mode.record.__name__: mode.record for mode in (*VERTICAL, *HORIZONTAL)})


# --- sensing, estimation, safety and faults (section IV's environment) -----------------------------

Efficiency = Annotated[Real, Field(ge=0.0, le=1.0)]
ThrusterName = Literal["port", "starboard", "fore", "aft"]


@_record
class Estimator:
    """The position estimator between fixes: ``kind`` names it (maresim.navigation.registry; the Kalman filter of
    maresim.navigation.kalman by default), the other keys are its tuning and gate.

    ``position_noise`` (m/s/sqrt(Hz)) and ``current_noise`` (m/s^2/sqrt(Hz)) are the process noise
    densities of the position and the current; ``initial_sigma`` (m) and ``initial_current_sigma``
    (m/s) the uncertainty at the start; a fix whose normalised innovation exceeds ``gate`` is rejected,
    and after ``max_rejections`` rejections in a row the next fix re-initialises the filter. With LBL ranges
    (maresim.navigation.range_ekf) a range is rejected when its innovation exceeds ``range_gate`` standard
    deviations, the deviation floored at sqrt(range_gate_floor^2 + (range_gate_slope r)^2) m at the range r.
    ``kind`` by default: the Kalman filter of fixes, or with LBL the filter of ranges (Mission.estimator_kind).
    """

    kind: Literal[ESTIMATOR_NAMES] | None = None
    position_noise: Positive = 0.005
    current_noise: Positive = 0.0005
    initial_sigma: Positive = 2.0
    initial_current_sigma: Positive = 0.3
    gate: Positive = 4.0
    max_rejections: Annotated[WholeNumber, Field(ge=1)] = 5
    range_gate: Positive = RANGE_TUNING_DEFAULTS["RANGE_GATE"]
    range_gate_floor: NonNegative = RANGE_TUNING_DEFAULTS["RANGE_GATE_FLOOR"]
    range_gate_slope: NonNegative = RANGE_TUNING_DEFAULTS["RANGE_GATE_SLOPE"]


@_record
class Origin:
    """Where the mission's NED origin lies on the Earth (WGS 84, degrees; north and east positive), so that
    an export can place the run on a map; maresim's simulation itself is in the local NED frame."""

    latitude: Real
    longitude: Real


@_record
class Safety:
    """The supervisor's limits: ``max_depth`` (m; default the vehicle's rated depth), the largest
    position uncertainty (1 sigma, m), what a thruster fault does, and the safe action on abort."""

    max_depth: Positive | None = None
    max_position_sigma: Positive = 20.0
    on_fault: Literal["abort", "continue"] = "continue"
    action: Literal["float", "surface"] = "float"


@_record
class LogSettings:
    """What the tick log keeps: ``rate_hz`` rows per second (default: every control tick). It must divide
    the control rate (a row every k-th tick); the run's last row is always kept, and the summary is
    computed on every tick whatever the rate."""

    rate_hz: Positive | None = None


@_record
class ThrusterFault:
    """From ``time`` (s) on, ``thruster`` delivers ``efficiency`` (0 to 1) of its force."""

    kind: Literal["thruster"] = "thruster"
    time: NonNegative
    thruster: ThrusterName
    efficiency: Efficiency


Fault = Annotated[Union[ThrusterFault, OutageFault], Field(discriminator="kind")]


#: Figures of the run summary (maresim.report.metrics) that ``[requirements]`` may bound from above (a run passes when every leg that
#: reports one stays at or below its bound). Which legs report which figure is declared in maresim.mission.loading
#: (MODE_FIGURES): a bound that no leg of a mission reports is refused there.
REQUIREMENT_METRICS = (
    "depth_rms", "depth_max_abs", "depth_overshoot", "time_to_depth", "time_to_depth_settled",
    "pitch_rms", "pitch_max_abs", "pitch_rms_deg", "pitch_max_abs_deg",
    "time_to_converge", "cross_track_rms", "cross_track_max", "turn_overshoot_max", "time_to_proximity",
    "radial_rms", "radial_max", "hold_rms", "hold_p95", "hold_max",
    "saturated_fraction", "thrust_effort", "estimation_error_rms", "good_fixes_rejected_fraction",
)


# --- legs and the mission --------------------------------------------------------------------------


@_record
class Until:
    """When a leg ends: the first condition met. With none, the leg lasts until ``max_time``.

    ``time`` is in seconds since the leg began; ``depth`` (m) ends the leg when the vehicle reaches
    it; ``arrived`` and ``laps`` belong to the horizontal modes that declare them (a mode's ``ends``), and
    what ``arrived`` means is stated once, in the ``until`` table of docs/missions.md.
    """

    time: Positive | None = None
    depth: Real | None = None
    arrived: Flag | None = None
    laps: Positive | None = None


@_record
class Leg:
    """One leg: a vertical and a horizontal manoeuvre flown together, and when to stop.

    A missing vertical part holds the depth the leg starts at; a missing horizontal part is
    ``velocity`` with u = r = 0.
    """

    name: Text
    vertical: Vertical | None = None
    horizontal: Horizontal | None = None
    until: Until = Until()


def _positioning_kind(value: Any) -> str:
    """The ``kind`` of a [positioning] table (``"fix"`` when it does not say)."""
    return value.get("kind", "fix") if isinstance(value, dict) else getattr(value, "kind", "fix")


#: ``[positioning]``: position fixes (the paper's, the default kind), LBL ranges (maresim.sensing.lbl) or USBL
#: fixes (maresim.sensing.usbl).
AnyPositioning = Annotated[Union[Annotated[Positioning, Tag("fix")], Annotated[LblPositioning, Tag("lbl")],
                                 Annotated[UsblPositioning, Tag("usbl")]], Discriminator(_positioning_kind)]


@_record
class Mission:
    """A whole mission file."""

    name: Annotated[str, AfterValidator(_folder_name)]
    vehicle: Text = "mares"
    seed: Annotated[WholeNumber, Field(ge=0)]
    max_time: Positive
    start: Start
    origin: Origin | None = None
    current: Current | None = None
    waves: Waves | None = None
    plant: Plant | None = None
    positioning: AnyPositioning | None = None
    sensors: Sensors = Sensors()
    estimator: Estimator = Estimator()
    safety: Safety = Safety()
    log: LogSettings = LogSettings()
    faults: tuple[Fault, ...] = ()
    requirements: dict[str, Annotated[Real, Field(ge=0.0)]] = Field(default_factory=dict)
    #: Overrides of the vehicle's gains file, ``{section: {key: value}}``; checked against that file by
    #: maresim.mission.loading (maresim.control.gains.override_gains).
    gains: dict[str, dict[str, Any]] = Field(default_factory=dict)
    legs: tuple[Leg, ...]

    @property
    def estimator_kind(self) -> str:
        """The estimator that flies: ``[estimator] kind``, else the default for the positioning's measurements
        (maresim.navigation.registry: a filter of ranges with LBL, the Kalman filter of fixes otherwise)."""
        if self.estimator.kind is not None:
            return self.estimator.kind
        return DEFAULT_RANGE_ESTIMATOR if isinstance(self.positioning, LblPositioning) else DEFAULT_ESTIMATOR
