"""The multi-AUV observation POMDP, vectorised over environments and AUVs.

One episode over the default 21 frames (Δt = 6 h)::

    frame     0      1      2     ...     20
              │ move │ move │           │
              sample sample sample ... sample     21 samples, 20 moves, done after the 20th
    reward           r_1    r_2   ...    r_20      r_grad from dtemp_rg[k-1], the change over
                                                   the step that ends at frame k; r_info of the
                                                   sample at frame k given all earlier ones

All environments run in lock-step (same frame). What the AUVs observe is
:class:`~auvplan.env.observation.Observer`'s (the global field held once, local patches, self
state); the reward is :mod:`auvplan.env.rewards`' table of terms; this class holds the state and
the kinematics that move it.

The interface follows Gymnasium's vector environments (``reset(seed=, options=) → (obs, info)``,
``step(actions) → (obs, reward, terminated, truncated, info)``, ``single_observation_space`` /
``observation_space`` and ``single_action_space`` / ``action_space``, ``num_envs``) without
subclassing ``gymnasium.vector.VectorEnv``: every environment ends at the same step and none
resets itself; :meth:`FleetEnv.step` after the end raises. docs/environment.md has the rest.
"""

from __future__ import annotations

import copy

import numpy as np
import xarray as xr
from gymnasium.vector.utils import batch_space

from auvplan.contracts import has_info, validate_field
from auvplan.env import kinematics, rewards, spaces
from auvplan.env.grid import FieldGrid, trilinear
from auvplan.env.info import InfoTables, SampleMemory
from auvplan.env.observation import Observer
from auvplan.env.obstacles import ObstacleField
from auvplan.env.scenario import Rewards, Scenario
from auvplan.env.serial_info import SerialInfo
from auvplan.errors import ConfigError

KMH_PER_MS = 3.6


class FleetEnv:
    """``n_envs`` copies of one scenario's fleet on one field.

    Parameters
    ----------
    field
        A field.nc dataset (see docs/formats.md).
    scenario
        The mission; its starts are checked against the field here.
    n_envs
        Number of environments stepped together.
    seed
        Seed of the environment's own ``numpy.random.Generator`` (start jitter).

    Attributes
    ----------
    single_observation_space, single_action_space
        One environment's: ``Dict(frame=Discrete(steps + 1), local=Box(n_auv, 3, 5, 5, 5), self=Box(n_auv, 7))``
        with the bounds of :mod:`auvplan.env.spaces`, and ``MultiDiscrete`` ``(n_auv,)`` of 81 actions.
    observation_space, action_space
        The same batched over the ``n_envs`` environments (``frame`` becomes ``MultiDiscrete`` ``(n_envs,)``,
        the actions ``MultiDiscrete`` ``(n_envs, n_auv)``).
    """

    def __init__(self, field: xr.Dataset, scenario: Scenario, n_envs: int = 1, seed: int | None = None):
        validate_field(field, field.encoding.get("source", "field"))
        if scenario.currents and "u" not in field:
            raise ConfigError(f"{scenario.source}: currents: the scenario needs currents but the field has no u, v")
        self.scenario, self.n_envs, self.n_auv = scenario, int(n_envs), scenario.n_auv
        self.grid = FieldGrid.from_field(field, scenario.vertical_cell_km)
        water = field["mask"].values.astype(bool)
        self.obstacles = ObstacleField.from_scenario(scenario, self.grid, water)
        self.n_frames = field.sizes["time"]
        self.steps = scenario.steps or self.n_frames - 1
        if self.steps > self.n_frames - 1:
            raise ConfigError(f"{scenario.source}: steps: {self.steps} moves need {self.steps + 1} frames, the field has {self.n_frames}")
        _check_step(field, scenario)
        self.observer = Observer(field, self.grid, self.obstacles, self.steps, scenario.step_hours)
        self.global_frames = self.observer.global_frames  # the field, held once (a view)
        self.local_patches, self.self_state = self.observer.local_patches, self.observer.self_state
        self._grad_score = np.nan_to_num(field["dtemp_rg"].values.astype(np.float64), nan=0.0)
        self._currents = _currents_kmh(field) if scenario.currents else None
        self.term_weights = rewards.weights(scenario.rewards)  # of every summed term of Eq. 9
        self._info_tables = InfoTables.from_field(field) if has_info(field) else None
        if self.term_weights["r_info"] > 0 and self._info_tables is None:
            raise ConfigError.naming(f"{scenario.source}: rewards.sampling: '{scenario.rewards.sampling}' needs the ensemble tables in the field "
                              f"({field.encoding.get('source', 'field')} has no info_gain): prep it with {{ensemble}}")
        self.info_scale = scenario.rewards.info_scale or (10.0 / max(self._info_tables.reference(water), 1e-12) if self._info_tables else 0.0)
        self.memory = self._new_memory()
        self.score_info = self.term_weights["r_info"] > 0  # r_info in step's info (and samples recorded); a planner may ask for it
        self.serial_info = self._new_serial_info(scenario.rewards.info_score == "serial" and self.score_info)
        self.starts = self._checked_starts()
        self.rng = np.random.default_rng(seed)
        self.t = 0
        self.pos = np.zeros((self.n_envs, self.n_auv, 3))
        self.heading = np.zeros((self.n_envs, self.n_auv))
        self.pitch = np.zeros((self.n_envs, self.n_auv))
        self.single_observation_space = spaces.observation_space(self.observer, self.n_auv, scenario.fleet.pitch_deg)
        self.single_action_space = spaces.joint_action_space((self.n_auv,))
        self._batch_spaces()

    @property
    def num_envs(self) -> int:
        """Gymnasium's name of :attr:`n_envs`."""
        return self.n_envs

    def _batch_spaces(self) -> None:
        self.observation_space = batch_space(self.single_observation_space, self.n_envs)
        self.action_space = spaces.joint_action_space((self.n_envs, self.n_auv))  # batch_space would make it a Box

    def _checked_starts(self) -> np.ndarray:
        """``(n_auv, 3)`` index starts; each must be in the region, in water and clear of obstacles."""
        starts = np.array([self.grid.to_index(*s) for s in self.scenario.fleet.starts])
        where = f"{self.scenario.source}: fleet.starts"
        for i, (point, given) in enumerate(zip(starts, self.scenario.fleet.starts)):
            label = f"{where}[{i}] {list(given)}"
            if not self.obstacles.inside_region(point):
                raise ConfigError(f"{label}: {self._outside(point, given)}")
            z, y, x = self.grid.nearest_cell(point)
            if not self.obstacles.water[z, y, x]:
                depth_m = self.grid.depth[z]
                raise ConfigError(f"{label}: on land or below the seabed (layer {z + 1} at {depth_m:.0f} m is not water there)")
            if self.obstacles.occupied(point, 0.0) or self.obstacles.in_static(point):
                raise ConfigError(f"{label}: inside an obstacle")
        return starts

    def _outside(self, point: np.ndarray, given) -> str:
        """Why the index position ``point`` of start ``given`` (lon, lat, 1-based layer) is outside the region: which coordinate,
        and the region's range of it (e.g. ``layer 28 of 8: …``)."""
        lo, hi = self.obstacles.region_lo, self.obstacles.region_hi
        if not lo[2] <= point[2] <= hi[2]:
            return (f"layer {given[2]:g} of {self.grid.depth.size}: outside the region's layers {lo[2] + 1:g} … {hi[2] + 1:g}"
                    + (" (a field of fewer layers than the scenario was written for?)" if given[2] > self.grid.depth.size else ""))
        low, high = self.grid.to_geo(lo), self.grid.to_geo(hi)
        for axis, name, key in ((0, "longitude", "lon"), (1, "latitude", "lat")):
            if not lo[axis] <= point[axis] <= hi[axis]:
                return f"{name} {given[axis]:g} outside the region's {low[key]:g} … {high[key]:g}"
        return "outside the region or the field"

    def _new_memory(self) -> SampleMemory | None:
        """The samples of the episode (every sample, the starts included), when the field has ensemble tables."""
        if self._info_tables is None:
            return None
        return SampleMemory(self._info_tables, self.grid, self.n_envs, (self.steps + 1) * self.n_auv)

    def _new_serial_info(self, wanted: bool) -> SerialInfo | None:
        """The exact ``r_info``'s per-environment anomalies (``rewards.info_score: serial``), else None."""
        if not wanted:
            return None
        return SerialInfo(self._info_tables, self.grid.lon, self.grid.lat, self.grid.depth, self.obstacles.water, self.n_envs)

    def resized(self, n_envs: int, serial_info: bool | None = None) -> FleetEnv:
        """The same fleet and field with another number of environments (static data shared, not copied).

        ``serial_info``: whether its ``r_info`` is the exact serial drop (default: as this environment's); False pays the
        tables' ``r_info`` (for copies whose anomalies would not follow the samples copied into their memory).
        """
        other = copy.copy(self)
        other.n_envs = int(n_envs)
        other.pos = np.zeros((other.n_envs, self.n_auv, 3))
        other.heading = np.zeros((other.n_envs, self.n_auv))
        other.pitch = np.zeros((other.n_envs, self.n_auv))
        other.rng = np.random.default_rng(self.rng.integers(2**63))
        other.memory = other._new_memory()
        other.serial_info = other._new_serial_info(self.serial_info is not None if serial_info is None else serial_info)
        other.t = 0
        other._batch_spaces()
        return other

    # -- episode ---------------------------------------------------------------------------
    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict[str, np.ndarray], dict]:
        """Put every AUV at its start (with jitter if configured) at frame 0; return ``(obs, info)``.

        A ``seed`` re-seeds the environment's generator first. ``options`` is Gymnasium's argument:
        no option is defined, and any given is ignored. ``info`` is empty.
        """
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self.t = 0
        self.pos = np.broadcast_to(self.starts, (self.n_envs, self.n_auv, 3)).copy()
        jitter = self.scenario.start_jitter_km
        if jitter > 0:
            offset_km = self.rng.normal(0.0, jitter, (self.n_envs, self.n_auv, 2))
            moved = self.pos.copy()
            moved[..., 0] += offset_km[..., 0] / self.grid.dx_km(self.pos[..., 1])
            moved[..., 1] += offset_km[..., 1] / self.grid.dy_km
            clear = self.obstacles.inside_region(moved) & ~self.obstacles.occupied(moved, 0.0)
            self.pos = np.where(clear[..., None], moved, self.pos)
        self.heading = np.full((self.n_envs, self.n_auv), np.deg2rad(self.scenario.fleet.heading_deg))
        self.pitch = np.full((self.n_envs, self.n_auv), np.deg2rad(self.scenario.fleet.pitch_deg))
        if self.memory is not None:
            self.memory.clear()
            if self.serial_info is not None:
                self.serial_info.reset()
            self.sample_info(self.pos, 0, score=False)
        return self.observe(), {}

    @property
    def dt_h(self) -> float:
        return self.scenario.step_hours

    def step(self, actions: np.ndarray):
        """Apply one action per AUV; return ``(obs, reward, terminated, truncated, info)``.

        ``actions`` is ``(n_envs, n_auv)`` ints in 0..80. ``reward`` is ``(n_envs, n_auv)``;
        ``terminated`` ``(n_envs,)`` bool, True after the last move (the mission's end: see
        docs/environment.md, "Episode"); ``truncated`` ``(n_envs,)``, always False; ``info``
        per-AUV ``(n_envs, n_auv)`` arrays plus ``fleet_reward`` ``(n_envs,)``.
        """
        if self.t >= self.steps:
            raise RuntimeError("episode is over: call reset()")
        actions = np.asarray(actions)
        if actions.shape != (self.n_envs, self.n_auv):
            raise ValueError(f"actions must have shape {(self.n_envs, self.n_auv)}, got {actions.shape}")
        move = self.transition(self.pos, self.heading, actions, self.t)
        self.pos, self.heading, self.pitch = move["pos"], move["heading"], move["pitch"]
        self.t += 1
        # samples are recorded only when someone scores them (the info reward, or a planner that asked):
        # a gradient run on a field with ensemble tables does not pay for the memory
        r_info = self.sample_info(self.pos, self.t) if self.score_info else 0.0
        pairwise = self.grid.km_between(self.pos[..., :, None, :], self.pos[..., None, :, :])
        parts = rewards.parts(self.arrival(move, self.t, pairwise, None, r_info), self.scenario.rewards)
        reward = rewards.combine(parts, self.term_weights, self.scenario.rewards.current_factor)
        distance = np.where(move["moved"], np.linalg.norm(move["move_km"], axis=-1), 0.0)
        info = self._info(parts, move["collided"], move["out_of_range"], distance, reward)
        terminated = np.full(self.n_envs, self.t >= self.steps)
        return self.observe(), reward, terminated, np.zeros(self.n_envs, bool), info

    def arrival(self, move: dict[str, np.ndarray], frame: int, distance_km: np.ndarray, others, r_info=0.0) -> rewards.Arrival:
        """The reward terms' view of a :meth:`transition` ``move`` arriving at ``frame`` (see :class:`rewards.Arrival`)."""
        return rewards.Arrival(
            pos=move["pos"], frame=frame, heading=move["heading"], current=move["current"] if self._currents is not None else None,
            collided=move["collided"], out_of_range=move["out_of_range"], distance_km=distance_km, others=others,
            gradient_score=self._grad_score, r_info=r_info,
        )

    def transition(self, pos: np.ndarray, heading: np.ndarray, actions: np.ndarray, frame: int) -> dict[str, np.ndarray]:
        """Where AUVs at ``pos`` ``(..., 3)`` with ``heading`` go under ``actions`` from ``frame``; no state changes.

        Arrays broadcast (e.g. ``pos`` ``(E, A, 1, 3)`` against ``actions`` ``(E, A, 81)`` to
        try every action). Returns ``pos`` (after the move; unchanged where blocked),
        ``heading``, ``pitch``, ``current`` (east, north km/h at departure), ``move_km``,
        ``collided``, ``out_of_range``, ``moved``.
        """
        pitch, turn = kinematics.decode(actions)
        heading = kinematics.wrap_angle(heading + turn)
        current = self._current_at(pos, frame)
        move_km = kinematics.displacement_km(self.scenario.fleet.speed_kmh, pitch, heading, current, self.dt_h)
        target = pos + self._km_to_index(move_km, pos)
        out_of_range = ~self.obstacles.inside_region(target)
        collided = self.obstacles.segment_blocked(np.broadcast_to(pos, target.shape), target, frame * self.dt_h, self.dt_h)
        moved = ~(out_of_range | collided)
        return {
            "pos": np.where(moved[..., None], target, pos), "heading": heading, "pitch": pitch, "current": current,
            "move_km": move_km, "collided": collided, "out_of_range": out_of_range, "moved": moved,
        }

    def action_mask(self) -> np.ndarray:
        """``(n_envs, n_auv, 81)`` bool, the valid actions of the coming step: False for a move that would be
        blocked (land, seabed, a static or dynamic obstacle) or end outside the region, True for the others.

        An AUV with no valid move (boxed in) gets every action allowed, so a policy always has a choice.
        A masked move is not refused by :meth:`step`: it leaves the AUV in place with the penalty.
        """
        actions = np.broadcast_to(np.arange(kinematics.N_ACTIONS), (self.n_envs, self.n_auv, kinematics.N_ACTIONS))
        move = self.transition(self.pos[:, :, None, :], self.heading[..., None], actions, self.t)
        allowed = move["moved"]
        return allowed | ~allowed.any(axis=-1, keepdims=True)

    def candidate_rewards(self, sampling: dict[str, float] | None = None, sequential: bool = False, cfg: Rewards | None = None) -> np.ndarray:
        """``(n_envs, n_auv, 81)``: each AUV's immediate reward for every action, the others staying put.

        ``cfg`` is the rewards block to score with (default: the scenario's; a planner may weigh the
        terms its own way); ``sampling`` overrides its weights of the sampling terms (``{"gradient": w, "info": w}``).
        With ``sequential``, AUV i's ``r_info`` is conditioned on the best actions of AUVs 0..i−1
        (the fleet's samples of this step shared, as in :meth:`step`); the memory is left as it was.
        """
        cfg = self.scenario.rewards if cfg is None else cfg
        weights = self.term_weights if sampling is None and cfg is self.scenario.rewards else rewards.weights(cfg, sampling)
        actions = np.broadcast_to(np.arange(kinematics.N_ACTIONS), (self.n_envs, self.n_auv, kinematics.N_ACTIONS))
        move = self.transition(self.pos[:, :, None, :], self.heading[..., None], actions, self.t)
        new = move["pos"]  # [E, A, 81, 3]
        distance = self.grid.km_between(new[..., None, :], self.pos[:, None, None, :, :])  # [E, A, 81, A]
        others = ~np.eye(self.n_auv, dtype=bool)[:, None, :]  # [A, 1, A]
        arrival = self.arrival(move, self.t + 1, distance, others)
        current_factor = cfg.current_factor
        if weights["r_info"] == 0:
            return rewards.combine(rewards.parts(arrival, cfg), weights, current_factor)
        if self.memory is None:
            raise ConfigError.naming(f"{self.scenario.source}: the info reward needs a field prepped with {{ensemble}}")
        where, anomaly, index = self.memory.locate(new.reshape(self.n_envs, -1, 3), self.t + 1)
        if not sequential:
            arrival.r_info = (self.memory.reward(where, anomaly, index) * self.info_scale).reshape(new.shape[:-1])
            return rewards.combine(rewards.parts(arrival, cfg), weights, current_factor)
        parts = rewards.parts(arrival, cfg)
        out, mark, span = np.empty(new.shape[:-1]), self.memory.count, kinematics.N_ACTIONS
        envs = np.arange(self.n_envs)
        for i in range(self.n_auv):
            own = slice(i * span, (i + 1) * span)
            mine = {name: np.broadcast_to(part, out.shape)[:, i] for name, part in parts.items()}
            mine["r_info"] = self.memory.reward(where[:, own], anomaly[:, own], tuple(x[:, own] for x in index)) * self.info_scale
            out[:, i] = rewards.combine(mine, weights, current_factor)
            best = i * span + out[:, i].argmax(axis=-1)
            self.memory.add(where[envs, best], anomaly[envs, best])
        self.memory.count = mark
        return out

    def sample_info(self, pos: np.ndarray, frame: int, score: bool = True) -> np.ndarray:
        """Record the fleet's samples at ``pos`` ``(n_envs, n_auv, 3)`` and ``frame``, in AUV order; return their
        ``r_info`` in reward units (``(n_envs, n_auv)``; zeros when not ``score``d or without ensemble tables).

        AUV i's reward is conditioned on every earlier sample and on AUVs 0..i−1 of this frame: by the tables, or with
        ``rewards.info_score: serial`` the exact serial drop (the tables' memory is kept either way, for previews).
        """
        out = np.zeros(pos.shape[:2])
        if self.memory is None:
            return out
        where, anomaly, index = self.memory.locate(pos, frame)
        exact = None if self.serial_info is None else self.serial_info.assimilate(np.stack(self.grid.nearest_cell(pos), axis=-1), frame)
        if not score:
            self.memory.add(where, anomaly)
            return out
        tables = self.memory.record(where, anomaly, index)  # the fleet in one pass, AUV i after AUV i − 1
        return (tables if exact is None else exact) * self.info_scale

    def _km_to_index(self, move_km: np.ndarray, pos: np.ndarray) -> np.ndarray:
        scale = np.stack(
            [self.grid.dx_km(pos[..., 1]), np.full(pos.shape[:-1], self.grid.dy_km), np.full(pos.shape[:-1], self.grid.layer_km)], axis=-1
        )
        return move_km / scale

    def _current_at(self, pos: np.ndarray, frame: int) -> tuple[np.ndarray, np.ndarray]:
        """Current (east, north) in km/h at index positions and a frame; zeros with currents off."""
        if self._currents is None:
            zero = np.zeros(pos.shape[:-1])
            return zero, zero
        u, v = self._currents
        return trilinear(u, frame, pos), trilinear(v, frame, pos)

    def observe(self) -> dict[str, np.ndarray]:
        """``frame`` (n_envs,), ``local`` (n_envs, n_auv, 3, 5, 5, 5), ``self`` (n_envs, n_auv, 7) (:class:`Observer`)."""
        return {
            "frame": np.full(self.n_envs, self.t, dtype=np.int64),
            "local": self.local_patches(self.pos, self.t),
            "self": self.self_state(self.pos, self.heading, self.pitch, self.t),
        }

    def _info(self, parts, collided, out_of_range, distance, reward) -> dict[str, np.ndarray]:
        geo = self.grid.to_geo(self.pos)
        return {
            **geo,
            "heading": np.rad2deg(self.heading),
            "frame": np.full((self.n_envs, self.n_auv), self.t),
            **parts,
            "collided": collided,
            "out_of_range": out_of_range,
            "distance_km": distance,
            "ground_speed_kmh": distance / self.dt_h,
            "fleet_reward": reward.sum(axis=-1),
        }

def _check_step(field: xr.Dataset, scenario: Scenario) -> None:
    """The scenario's Δt must be the field's frame interval: one move per frame."""
    if field.sizes["time"] < 2:
        return
    interval_h = float((field.time.values[1] - field.time.values[0]) / np.timedelta64(1, "h"))
    if abs(interval_h - scenario.step_hours) > 1e-6:
        raise ConfigError(f"{scenario.source}: step_hours: {scenario.step_hours} h, but the field's frames are {interval_h:g} h apart "
                          "(one move per frame: prep the field with that --interval, or change step_hours)")


def _currents_kmh(field: xr.Dataset) -> tuple[np.ndarray, np.ndarray]:
    """u, v of the field in km/h with land as 0, ``(T, L, H, W)`` each."""
    return tuple(np.nan_to_num(field[name].values.astype(np.float64), nan=0.0) * KMH_PER_MS for name in ("u", "v"))
