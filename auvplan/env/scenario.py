"""Scenarios: the fleet, its start points, obstacles, rewards and region, from YAML.

Positions are ``[lon, lat, layer]`` with the paper's 1-based layers; headings are degrees
counter-clockwise from east (0 = east, 90 = north); pitch is degrees, positive = diving
(towards deeper layers). See ``examples/scenarios/`` for the paper's Tables 2, 4 and 6.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from auvplan.choices import EDGES, INFO_REWARDS
from auvplan.da.observe import Sensor
from auvplan.env.grid import FieldGrid
from auvplan.errors import ConfigError
from auvplan.schema import MAGNITUDE, from_dict, load_yaml, number_problems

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
    info_score
        How ``r_info`` is computed: ``tables`` (the default: the fast approximation of :mod:`auvplan.env.info`) or
        ``serial`` (the exact drop by the serial square-root update of each environment's anomalies,
        :mod:`auvplan.env.serial_info`; previews such as :meth:`FleetEnv.candidate_rewards` stay on the tables).
    """

    d_min_km: float = 10.0
    k_collab: float = 0.01
    penalty: float = -10.0
    sampling: str = "gradient"
    info_scale: float | None = None
    current_factor: bool = True
    info_score: str = "tables"

    def problems(self) -> list[str]:
        """The sampling mix and the info scale, checked (messages start with their key; see :mod:`auvplan.schema`)."""
        found = []
        try:
            self.sampling_weights()
        except ValueError as err:
            found.append(f"sampling: '{self.sampling}': {err}")
        found += number_problems(self.k_collab, "k_collab") + number_problems(self.penalty, "penalty")
        if self.info_scale is not None and not self.info_scale > 0:
            found.append(f"info_scale: must be positive, got {self.info_scale}")
        if self.info_score not in INFO_REWARDS:
            found.append(f"info_score: must be one of {', '.join(INFO_REWARDS)}, got {self.info_score!r}")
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
                weight = float(words[0])
                if number_problems(weight, "weight", 0.0):
                    raise ValueError(f"the weight {words[0]} of {words[1]} must be a finite number from 0 to {MAGNITUDE:g}")
                weights[words[1]] += weight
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
    sensor
        The instrument that takes the samples (:class:`~auvplan.da.observe.Sensor`: noise, bias, position and depth
        error), apart from the error a filter assumes.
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
    sensor: Sensor = Sensor()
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
        yield from (f"sensor.{problem}" for problem in self.sensor.problems())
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


# Where a fleet made for a box enters it (auvplan.choices.EDGES but auto), and the heading that carries it across the box
# (degrees counter-clockwise from east)
ENTRY_HEADINGS = {"east": 180.0, "west": 0.0, "north": 270.0, "south": 90.0}
INSIDE_CELLS = 1e-3  # a start's cell centre lies this far (in cells) inside the box, so that rounding never puts it on the edge


def scenario_for_box(field, lon: Bounds, lat: Bounds, *, auvs: int | None = None, layer: int = 1, edge: str = "auto",
                     spacing_km: float = 100.0, name: str = "box") -> dict:
    """A scenario for a lon/lat box of a field: the fleet enters from one edge, its starts in water.

    The starts are the first water cells met coming into the box from ``edge`` (the centre of the
    cell in each row, for ``east``/``west``, or column, for ``north``/``south``), spread evenly
    along it; every AUV heads across the box towards the opposite edge; the region is the box.
    Only cells whose centres lie inside the box count (a centre on its edge does not).

    Parameters
    ----------
    field : xarray.Dataset
        A field.nc (``auvplan prep``): ``mask`` ``(depth, lat, lon)`` of water cells on ascending,
        evenly spaced ``lon``, ``lat`` (degrees) and ``depth`` (m), its ``time`` frames, and ``u``,
        ``v`` if it has currents.
    lon, lat : (float, float)
        West, east and south, north bounds of the box, degrees (longitudes in −180…180 or 0–360).
    auvs : int, optional
        Fleet size; default one AUV per ``spacing_km`` of water along the edge (at least one).
    layer : int
        1-based layer of the starts (1: the shallowest).
    edge : {"auto", "east", "west", "north", "south"}
        Where the fleet enters; ``auto``: the edge of the box with the most water cells at ``layer``
        (ties in the order east, west, north, south; east is the paper's Table 4).
    spacing_km : float
        Distance along the edge per AUV when ``auvs`` is not given, km.
    name : str
        The scenario's name.

    Returns
    -------
    dict
        The mapping a scenario YAML holds (name, description, currents, step_hours, fleet with
        ``heading_deg`` and ``starts`` as ``[lon, lat, layer]``, region), checked by
        :meth:`Scenario.from_mapping`; ``currents`` is on when the field has ``u`` and ``v``,
        ``step_hours`` is the field's frame interval.

    Raises
    ------
    ConfigError
        A malformed box, a box outside the field or between its cell centres, one that is all
        land (at every depth, or at ``layer``), a layer the field lacks, or more AUVs than the edge
        has water cells.
    """
    where = field.encoding.get("source", "field")
    box = f"box lon {_bounds_text(lon)}, lat {_bounds_text(lat)}"
    if not np.isfinite([*lon, *lat]).all():
        raise ConfigError(f"{box}: the bounds must be finite numbers")
    if not (lon[0] < lon[1] and lat[0] < lat[1]):
        raise ConfigError(f"{box}: each lower bound must be below its upper bound (west < east, south < north)")
    if not (-90 <= lat[0] and lat[1] <= 90 and -180 <= lon[0] and lon[1] <= 360):
        raise ConfigError(f"{box}: longitudes must lie in -180…360 and latitudes in -90…90")
    if edge not in EDGES:
        raise ConfigError(f"{box}: edge must be one of {', '.join(EDGES)}, got '{edge}'")
    if auvs is not None and auvs < 1:
        raise ConfigError(f"{box}: auvs: at least one AUV is needed, got {auvs}")
    if not 0 < spacing_km < math.inf:
        raise ConfigError(f"{box}: spacing_km: must be positive and finite, got {spacing_km}")
    grid = FieldGrid.from_field(field)
    n_layer, n_lat, n_lon = grid.shape
    extent = (f"lon {grid.lon[0]:.3f}…{grid.lon[-1]:.3f}, lat {grid.lat[0]:.3f}…{grid.lat[-1]:.3f}, "
              f"cells {grid.dlon:.3g}° × {grid.dlat:.3g}°")
    x = grid.to_index(np.array(lon, float), float(np.mean(lat)), 1.0)[..., 0]  # in the field's longitude convention
    y = (np.array(lat, float) - grid.lat[0]) / grid.dlat
    if x[0] > x[1]:
        raise ConfigError(f"{box}: crosses the longitude seam of {where} ({extent}); give it in the field's convention")
    if x[1] < 0 or x[0] > n_lon - 1 or y[1] < 0 or y[0] > n_lat - 1:
        raise ConfigError(f"{box} lies outside the field {where} ({extent})")
    # the cells whose centres lie inside the box by a margin that the starts' rounding (5 decimals) cannot undo
    cols = np.arange(max(0, math.ceil(x[0] + INSIDE_CELLS)), min(n_lon - 1, math.floor(x[1] - INSIDE_CELLS)) + 1)
    rows = np.arange(max(0, math.ceil(y[0] + INSIDE_CELLS)), min(n_lat - 1, math.floor(y[1] - INSIDE_CELLS)) + 1)
    if not (cols.size and rows.size):
        raise ConfigError(f"{box} holds no cell centre of {where} ({extent}): widen it")
    if not 1 <= layer <= n_layer:
        raise ConfigError(f"{box}: layer {layer}: {where} has layers 1…{n_layer} ({grid.depth[0]:.0f}…{grid.depth[-1]:.0f} m)")
    water = field["mask"].values.astype(bool)[:, rows][:, :, cols]  # (depth, rows, cols) of the box
    if not water.any():
        raise ConfigError(f"{box} is all land in {where}: no water cell at any depth")
    if not water[layer - 1].any():
        wet = [k + 1 for k in range(n_layer) if water[k].any()]
        layers = f"{wet[0]}…{wet[-1]}" if wet == list(range(wet[0], wet[-1] + 1)) else ", ".join(map(str, wet))
        raise ConfigError(f"{box}: no water at layer {layer} ({grid.depth[layer - 1]:.0f} m) in {where}; "
                          f"the box has water at layers {layers}: start in one of them")
    wet = water[layer - 1]
    # the water cells on each edge's own outer line, and the first water cell of each line coming in from the edge
    outer = {"east": wet[:, -1], "west": wet[:, 0], "north": wet[-1, :], "south": wet[0, :]}
    if edge == "auto":
        edge = max(ENTRY_HEADINGS, key=lambda e: int(outer[e].sum()))  # max keeps the first of equal counts
    across = wet if edge in ("east", "west") else wet.T  # one line per row (east/west) or column (north/south)
    lines = np.flatnonzero(across.any(axis=1))
    firsts = [np.flatnonzero(across[i])[-1 if edge in ("east", "north") else 0] for i in lines]
    cells = [(rows[i], cols[j]) if edge in ("east", "west") else (rows[j], cols[i]) for i, j in zip(lines, firsts)]
    along_km = grid.dy_km if edge in ("east", "west") else float(grid.dx_km((rows[0] + rows[-1]) / 2))
    n = auvs or max(1, min(len(cells), round(len(cells) * along_km / spacing_km)))
    if n > len(cells):
        raise ConfigError(f"{box}: {n} AUVs need {n} water cells along the {edge} edge at layer {layer}, "
                          f"{where} has {len(cells)} there (one AUV per cell)")
    chosen = [cells[int((k + 0.5) * len(cells) / n)] for k in range(n)]
    starts = [[round(float(grid.lon[j]), 5), round(float(grid.lat[i]), 5), layer] for i, j in chosen]
    interval_h = float((field.time.values[1] - field.time.values[0]) / np.timedelta64(1, "h")) if field.sizes["time"] > 1 else 6.0
    mapping = {
        "name": name,
        "description": (f"{n} AUV{'s' * (n > 1)} entering {box[4:]} from the {edge} at layer {layer} "
                        f"({grid.depth[layer - 1]:.0f} m) of {Path(str(where)).name}"),
        "currents": "u" in field and "v" in field,
        "step_hours": interval_h,
        "fleet": {"heading_deg": ENTRY_HEADINGS[edge], "starts": starts},
        "region": {"lon": [float(lon[0]), float(lon[1])], "lat": [float(lat[0]), float(lat[1])]},
    }
    Scenario.from_mapping(mapping, f"<scenario for the {box}>")
    return mapping


def _bounds_text(bounds: Bounds) -> str:
    return f"[{bounds[0]:g}, {bounds[1]:g}]"
