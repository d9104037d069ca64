"""Scenarios: the fleet, its start points, obstacles, rewards and region, from YAML.

Positions are ``[lon, lat, layer]`` with the paper's 1-based layers; headings are degrees
counter-clockwise from east (0 = east, 90 = north); pitch is degrees, positive = diving
(towards deeper layers). See ``examples/scenarios/`` for the paper's Tables 2, 4 and 6.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

from auvplan.schema import from_dict, load_yaml

Point = tuple[float, float, float]
Bounds = tuple[float, float]


@dataclass(frozen=True)
class Fleet:
    """The homogeneous AUV fleet.

    Attributes
    ----------
    starts
        ``[lon, lat, layer]`` of each AUV (degrees, degrees, 1-based layer).
    heading_deg
        Initial heading of every AUV, degrees counter-clockwise from east.
    pitch_deg
        Initial pitch, degrees, positive diving.
    speed_kmh
        Speed through the water, km/h (the paper: 7).
    """

    starts: tuple[Point, ...]
    heading_deg: float = 0.0
    pitch_deg: float = 0.0
    speed_kmh: float = 7.0


@dataclass(frozen=True)
class Rewards:
    """Parameters of Eq. 11 and of the penalties of Eq. 13–14.

    Attributes
    ----------
    d_min_km
        Closer than this to another AUV gives ``r_collab = penalty`` (Eq. 11).
    k_collab
        ``r_collab = (k / n) · Σ_j d_ij`` with distances in km otherwise.
    penalty
        Value of ``r_collab`` below d_min, ``r_obst`` on collision, ``r_range`` out of range.
    sampling
        The sampling term of Eq. 9: ``gradient`` (the paper's Eq. 10, ``r_grad``), ``info``
        (``r_info``, the ensemble's error-variance reduction; needs a field prepped with
        ``--ensemble``) or a weighted mix such as ``0.5 gradient + 0.5 info``.
    info_scale
        Reward per °C² of ``r_info``; default: 10 divided by the field's 99th percentile of the
        first-sample gain, so that ``r_info`` spans about the range of ``r_grad``.
    current_factor
        Eq. 9's factor ``(1 + r_cur)`` on the sampling term (the paper's reward). ``false`` weighs
        the sampling term on its own while the currents still carry the AUVs (``r_cur`` is then
        recorded but not paid): the setting for planning on the value of information.
    """

    d_min_km: float = 10.0
    k_collab: float = 0.01
    penalty: float = -10.0
    sampling: str = "gradient"
    info_scale: float | None = None
    current_factor: bool = True

    def problems(self) -> list[str]:
        """The sampling mix and the info scale, checked (messages start with their key; see :mod:`auvplan.schema`)."""
        found = []
        try:
            self.sampling_weights()
        except ValueError as err:
            found.append(f"sampling: '{self.sampling}': {err}")
        if self.info_scale is not None and not self.info_scale > 0:
            found.append(f"info_scale: must be positive, got {self.info_scale}")
        return found

    def sampling_weights(self) -> dict[str, float]:
        """``{"gradient": w, "info": w}`` of :attr:`sampling`; raises ValueError for a malformed one."""
        from auvplan.env.rewards import sampling_names

        weights = dict.fromkeys(sampling_names(), 0.0)  # gradient, info, … (the sampling terms of auvplan.env.rewards.TERMS)
        for term in self.sampling.split("+"):
            words = term.split()
            if len(words) == 1 and words[0] in weights:
                weights[words[0]] += 1.0
            elif len(words) == 2 and words[1] in weights:
                weights[words[1]] += float(words[0])
            else:
                names = "|".join(weights)
                raise ValueError(f"'{term.strip()}' is not one of {names} or 'WEIGHT {names}'")
        if not any(weights.values()) or any(w < 0 for w in weights.values()):
            raise ValueError("weights must be non-negative and not all zero")
        return weights


@dataclass(frozen=True)
class Region:
    """Where the AUVs may go; each bound defaults to the field's extent. ``layers`` are 1-based."""

    lon: Bounds | None = None
    lat: Bounds | None = None
    layers: Bounds | None = None


@dataclass(frozen=True)
class Sphere:
    """A static sphere: centre ``[lon, lat, layer]`` and radius in km (layers count as the vertical cell size)."""

    centre: Point
    radius_km: float


@dataclass(frozen=True)
class Cuboid:
    """A static axis-aligned box: lon and lat bounds (degrees) and 1-based layer bounds (whole layers, inclusive)."""

    lon: Bounds
    lat: Bounds
    layers: Bounds


@dataclass(frozen=True)
class DynamicCuboid:
    """A box in uniform linear motion: its bounds at the first frame and its velocity (east, north) in km/h."""

    lon: Bounds
    lat: Bounds
    layers: Bounds
    velocity_kmh: tuple[float, float]


@dataclass(frozen=True)
class Obstacles:
    """Static spheres and cuboids, and dynamic cuboids (islands and seabed come from the field's mask)."""

    spheres: tuple[Sphere, ...] = ()
    cuboids: tuple[Cuboid, ...] = ()
    dynamic: tuple[DynamicCuboid, ...] = ()


@dataclass(frozen=True)
class Scenario:
    """One observation mission.

    Attributes
    ----------
    fleet
        The AUVs and their starts.
    name, description
        For reports.
    currents
        Whether currents move the AUVs and enter the reward (needs ``u``, ``v`` in field.nc).
    step_hours
        Δt between samples, h (the paper: 6).
    steps
        Moves per episode; default: one per frame after the first (20 for 21 frames).
    vertical_cell_km
        Size of one layer in the kinematics, km; default: the grid's north–south cell size,
        which is what positions given in layers imply (see docs/interpretations.md).
    start_jitter_km
        Standard deviation of a random horizontal offset of each start at reset (0 = none).
    region, rewards, obstacles
        See their classes.
    """

    fleet: Fleet
    name: str = "scenario"
    description: str = ""
    currents: bool = False
    step_hours: float = 6.0
    steps: int | None = None
    vertical_cell_km: float | None = None
    start_jitter_km: float = 0.0
    region: Region = Region()
    rewards: Rewards = Rewards()
    obstacles: Obstacles = Obstacles()
    source: str = field(default="<scenario>", compare=False, metadata={"internal": True})

    @property
    def n_auv(self) -> int:
        return len(self.fleet.starts)

    @classmethod
    def from_yaml(cls, path: str | Path) -> Scenario:
        """Load and check a scenario file; every problem names the file and the key."""
        return replace(from_dict(cls, load_yaml(path), str(path)), source=str(path))

    @classmethod
    def from_mapping(cls, data: dict, source: str = "<scenario>") -> Scenario:
        """Build and check a scenario from plain data (as read from YAML)."""
        return replace(from_dict(cls, data, source), source=source)

    def problems(self) -> list[str]:
        """Every value out of its range, each message starting with its key (see :mod:`auvplan.schema`)."""
        return list(self._range_problems())

    def _range_problems(self):
        if not self.fleet.starts:
            yield "fleet.starts: at least one AUV is needed"
        for i, (lon, lat, layer) in enumerate(self.fleet.starts):
            if not (-180 <= lon <= 360 and -90 <= lat <= 90 and layer >= 1):
                yield f"fleet.starts[{i}]: {[lon, lat, layer]} is not [lon, lat, 1-based layer]"
        for key, value in (("fleet.speed_kmh", self.fleet.speed_kmh), ("step_hours", self.step_hours)):
            if not 0 < value < math.inf:  # False for NaN too
                yield f"{key}: must be positive and finite, got {value}"
        yield from _magnitude_problems(self)
        if self.steps is not None and self.steps < 1:
            yield f"steps: must be at least 1, got {self.steps}"
        if self.vertical_cell_km is not None and self.vertical_cell_km <= 0:
            yield f"vertical_cell_km: must be positive, got {self.vertical_cell_km}"
        for key, value in (("start_jitter_km", self.start_jitter_km), ("rewards.d_min_km", self.rewards.d_min_km)):
            if value < 0:
                yield f"{key}: must not be negative, got {value}"
        yield from (f"rewards.{problem}" for problem in self.rewards.problems())
        for i, sphere in enumerate(self.obstacles.spheres):
            if sphere.radius_km <= 0:
                yield f"obstacles.spheres[{i}].radius_km: must be positive, got {sphere.radius_km}"
        boxes = [("region", self.region)] + [(f"obstacles.cuboids[{i}]", c) for i, c in enumerate(self.obstacles.cuboids)]
        boxes += [(f"obstacles.dynamic[{i}]", c) for i, c in enumerate(self.obstacles.dynamic)]
        for key, box in boxes:
            for axis in ("lon", "lat", "layers"):
                bounds = getattr(box, axis)
                if bounds is not None and bounds[0] > bounds[1]:
                    yield f"{key}.{axis}: lower bound {bounds[0]} is above upper bound {bounds[1]}"



# The largest value each key may take (units as the key says): far beyond any mission, far below where the
# kinematics overflow (a speed of 1e308 km/h makes every position infinite).
LIMITS = {"fleet.speed_kmh": 1000.0, "step_hours": 8760.0, "vertical_cell_km": 1000.0, "start_jitter_km": 10_000.0,
          "rewards.d_min_km": 40_000.0}
SMALLEST = {"vertical_cell_km": 1e-3}  # a layer thinner than a metre turns every dive into millions of cells


def _magnitude_problems(scenario: Scenario):
    """Finite values too large (or too small) for the kinematics, each message starting with its key."""
    values = {"fleet.speed_kmh": scenario.fleet.speed_kmh, "step_hours": scenario.step_hours, "vertical_cell_km": scenario.vertical_cell_km,
              "start_jitter_km": scenario.start_jitter_km, "rewards.d_min_km": scenario.rewards.d_min_km}
    for key, value in values.items():
        if value is not None and math.isfinite(value) and abs(value) > LIMITS[key]:
            yield f"{key}: must be at most {LIMITS[key]:g}, got {value:g}"
        elif value is not None and 0 < value < SMALLEST.get(key, 0.0):
            yield f"{key}: must be at least {SMALLEST[key]:g}, got {value:g}"
    for i, sphere in enumerate(scenario.obstacles.spheres):
        if sphere.radius_km > LIMITS["rewards.d_min_km"]:
            yield f"obstacles.spheres[{i}].radius_km: must be at most {LIMITS['rewards.d_min_km']:g}, got {sphere.radius_km:g}"
    for i, box in enumerate(scenario.obstacles.dynamic):
        if max(map(abs, box.velocity_kmh)) > LIMITS["fleet.speed_kmh"]:
            yield f"obstacles.dynamic[{i}].velocity_kmh: must be at most {LIMITS['fleet.speed_kmh']:g} in each direction, got {box.velocity_kmh}"
