"""Non-myopic planning without learning: a policy-improvement rollout on top of info-greedy
(Bertsekas' multiagent rollout, with the fleet's information as the objective).

At every step each AUV in turn (the AUVs before it keep the moves they just chose, those after
it act as info-greedy) takes its ``candidates`` best moves by the info-greedy score, rolls the
whole fleet forward with info-greedy from each of them on copies of the environment — the ``K``
candidates as ``K`` environments stepped together (:meth:`FleetEnv.resized`), the memory of
samples copied into them — over the current move and ``horizon`` more, and keeps the candidate
whose rollout earns the most information (the sum of ``r_info`` over the AUVs and the rollout's
moves). Info-greedy's own move is always the first candidate and wins ties, so with the
horizon reaching the window's end the plan's information is at least info-greedy's; with a
shorter horizon it is a truncated rollout (the usual approximation). Needs a field prepped with
``--ensemble``.

Cost: per step, ``n_auv`` rollouts of ``horizon + 1`` moves on ``K`` environments, so about
``n_auv · K · (horizon + 1)`` info-greedy moves of the fleet per step.
"""

from __future__ import annotations

import copy

import numpy as np

from auvplan.env import FleetEnv
from auvplan.env.info import InfoTables
from auvplan.env.kinematics import N_ACTIONS
from auvplan.errors import ConfigError
from auvplan.geo import KM_PER_DEG
from auvplan.planners.info_greedy import INFO_ONLY, information_only

DEFAULT_HORIZON = 4  # moves looked ahead after the current one
DEFAULT_CANDIDATES = 4  # moves tried per AUV and step
NO_SAMPLING = {"gradient": 0.0, "info": 0.0}
FREE = -1  # in a ``forced`` array: the AUV chooses by the info-greedy score
SCORES = ("info", "serial")  # what a rollout earns (InfoRolloutPlanner's ``score``)
GC_TO_GAUSSIAN = 2.0 * np.sqrt(10.0 / 3.0)  # Gaspari–Cohn of support radius r ≈ Gaussian of length scale r / this


class InfoRolloutPlanner:
    """Policy-improvement rollout of info-greedy.

    Parameters
    ----------
    seed
        Unused (the planner is deterministic); accepted like every baseline's.
    horizon
        Moves rolled out after the current one (0 … the window's steps − 1); the rollout is cut at
        the window's end.
    candidates
        Moves tried per AUV and step (1 … 81); 1 is info-greedy.
    score
        What a rollout earns: ``"info"``, the sum of the environment's ``r_info``; ``"serial"``, the exact
        drop of the error variance of the rollout's samples in turn by the serial square-root update
        (:class:`SerialEnsemble`) on the field's EOF tables, given the episode's samples so far (an
        experiment of issue #22; one environment only).
    """

    name = "info-rollout"
    sampling = "info"  # the sampling term it optimises (None: the scenario's)

    def __init__(self, seed: int | None = None, horizon: int = DEFAULT_HORIZON, candidates: int = DEFAULT_CANDIDATES, score: str = "info"):
        del seed  # deterministic
        self.horizon, self.candidates = _checked(horizon, "horizon", 0, None), _checked(candidates, "candidates", 1, N_ACTIONS)
        if score not in SCORES:
            raise ConfigError(f"score: must be one of {', '.join(SCORES)}, got {score!r}")
        self.score = score
        self._copies: FleetEnv | None = None
        self._serial: SerialEnsemble | None = None

    def reset(self, env: FleetEnv) -> None:
        if env.memory is None:
            raise ConfigError("--planner info-rollout needs a field prepped with --ensemble ENSEMBLE.nc")
        if self.horizon > env.steps - 1:
            raise ConfigError(f"--horizon: {self.horizon} moves after the first go past the window's {env.steps} moves "
                              f"(at most {env.steps - 1})")
        env.score_info = True  # report r_info in the paths even when the scenario samples the gradient
        self._copies = env.resized(env.n_envs * self.candidates)
        self._copies.score_info = True
        if self.score == "serial":
            if env.n_envs != 1:
                raise ConfigError("info-rollout: score 'serial' plans one environment")
            self._serial = SerialEnsemble.from_tables(env.memory.tables, env.grid, env.obstacles.water)
            for cell in _cells(env, env.pos)[0]:  # the starts
                self._serial.assimilate(cell, 0)

    def act(self, env: FleetEnv, obs: dict[str, np.ndarray]) -> np.ndarray:
        """``(n_envs, n_auv)`` actions: each AUV's best candidate by its rollout's information."""
        E, A, K = env.n_envs, env.n_auv, self.candidates
        moves = min(self.horizon, env.steps - env.t - 1) + 1  # the current move and the ones after it, within the window
        chosen = np.full((E, A), FREE)
        for i in range(A):
            scores, _ = sequential_scores(env, chosen)
            tried = np.argsort(-scores[:, i], axis=-1, kind="stable")[:, :K]  # [E, K]; tried[:, 0] is info-greedy's move
            forced = np.repeat(chosen, K, axis=0)  # [E·K, A]: the AUVs before i as chosen, i a candidate, the others free
            forced[:, i] = tried.ravel()
            value, samples = rollout_information(self._copies, env, forced, moves)
            if self._serial is not None:
                value = np.array([_serial_value(self._serial.copy(), [(f, cells[k]) for f, cells in samples]) for k in range(K)])
            chosen[:, i] = tried[np.arange(E), _best(value.reshape(E, K))]
        if self._serial is not None:
            arrival = env.transition(env.pos, env.heading, chosen, env.t)["pos"]
            _serial_value(self._serial, [(env.t + 1, _cells(env, arrival)[0])])  # the real samples of this step
        return chosen


def _cells(env: FleetEnv, pos: np.ndarray) -> np.ndarray:
    """``(..., 3)`` (z, y, x) cells of index positions ``(..., 3)``."""
    return np.stack(env.grid.nearest_cell(pos), axis=-1)


def _serial_value(state: SerialEnsemble, samples: list[tuple[int, np.ndarray]]) -> float:
    """Assimilate ``samples`` (frame, ``(n_auv, 3)`` cells) into ``state`` in turn; their summed variance drop, °C²."""
    return sum(state.assimilate(cell, frame) for frame, cells in samples for cell in cells)


def _best(value: np.ndarray) -> np.ndarray:
    """``(E,)`` index of the best of ``value`` ``(E, K)``; candidate 0 (the base policy's) unless another beats it beyond rounding."""
    base = value[:, :1]
    better = value > base + 1e-9 * np.maximum(np.abs(base), 1.0)
    return np.where(better.any(axis=1), np.where(better, value, -np.inf).argmax(axis=1), 0)


def _checked(value, key: str, low: int, high: int | None) -> int:
    """``value`` as an int in ``low … high``, else a one-line ConfigError naming the option."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low or (high is not None and value > high):
        span = f"{low} … {high}" if high is not None else f"≥ {low}"
        raise ConfigError(f"--{key}: must be an integer {span}, got {value!r}")
    return int(value)


def sequential_scores(env: FleetEnv, forced: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Info-greedy's scores with some AUVs' moves imposed.

    Parameters
    ----------
    env
        The environment (any ``n_envs``); its memory is left as it was.
    forced
        ``(n_envs, n_auv)`` action indices, :data:`FREE` (−1) where the AUV chooses.

    Returns
    -------
    scores, actions
        ``(n_envs, n_auv, 81)`` each AUV's Eq. 9 reward with ``r_info`` as the sampling term (reward
        units), its ``r_info`` conditioned on every earlier sample and on the moves of the AUVs before
        it (imposed or chosen); and the ``(n_envs, n_auv)`` moves (imposed, else the best score,
        ties to the lowest index). With nothing imposed this is info-greedy's ``env.candidate_rewards(INFO_ONLY,
        sequential=True, cfg=information_only(...))``.
    """
    rest, coefficient = _score_parts(env)
    E, A = forced.shape
    new = env.transition(env.pos[:, :, None, :], env.heading[..., None], np.arange(N_ACTIONS), env.t)["pos"]
    where, anomaly, index = env.memory.locate(new.reshape(E, -1, 3), env.t + 1)
    scores, actions, mark, envs = np.empty(rest.shape), forced.copy(), env.memory.count, np.arange(E)
    try:
        for i in range(A):
            own = slice(i * N_ACTIONS, (i + 1) * N_ACTIONS)
            r_info = env.memory.reward(where[:, own], anomaly[:, own], tuple(x[:, own] for x in index)) * env.info_scale
            scores[:, i] = rest[:, i] + coefficient[:, i] * r_info
            actions[:, i] = np.where(forced[:, i] == FREE, scores[:, i].argmax(axis=-1), forced[:, i])
            taken = i * N_ACTIONS + actions[:, i]
            env.memory.add(where[envs, taken], anomaly[envs, taken])
    finally:
        env.memory.count = mark
    return scores, actions


def _score_parts(env: FleetEnv) -> tuple[np.ndarray, np.ndarray]:
    """Info-greedy's score of every move as ``rest + coefficient · r_info``, each ``(n_envs, n_auv, 81)``.

    The environment composes Eq. 9 from ``r_info``; it is affine in it (``(1 + r_cur) · r_info +
    r_collab + penalties`` today), with parts that do not depend on the memory of samples. They are read
    from two previews: without a sampling term (``rest``), and with ``r_info`` against an empty memory,
    where it is the first-sample reward ``r0`` (cheap: no conditioning), so ``coefficient = (preview −
    rest) / r0``. Where ``r0`` is 0 (no ensemble variance, no gain) every conditioned ``r_info`` is 0 too.
    """
    cfg = information_only(env.scenario.rewards)
    rest = env.candidate_rewards(NO_SAMPLING, cfg=cfg)
    new = env.transition(env.pos[:, :, None, :], env.heading[..., None], np.arange(N_ACTIONS), env.t)["pos"]
    mark = env.memory.count
    try:
        env.memory.count = 0
        first = env.candidate_rewards(INFO_ONLY, cfg=cfg)
        r0 = env.memory.reward(*env.memory.locate(new.reshape(env.n_envs, -1, 3), env.t + 1)).reshape(rest.shape) * env.info_scale
    finally:
        env.memory.count = mark
    with np.errstate(invalid="ignore", divide="ignore"):
        coefficient = np.where(r0 > 0, (first - rest) / r0, 0.0)
    return rest, coefficient


def load_state(copies: FleetEnv, env: FleetEnv, repeats: int) -> None:
    """Put ``copies`` (``n_envs · repeats`` environments) in ``env``'s state, each environment ``repeats`` times:
    positions, headings, pitches, frame and the memory of samples (its arrays up to ``count``)."""
    for key in ("pos", "heading", "pitch"):
        setattr(copies, key, np.repeat(getattr(env, key), repeats, axis=0))
    copies.t, count = env.t, env.memory.count
    copies.memory.where[:, :count] = np.repeat(env.memory.where[:, :count], repeats, axis=0)
    copies.memory.anomaly[:, :count] = np.repeat(env.memory.anomaly[:, :count], repeats, axis=0)
    copies.memory.count = count


def rollout_information(copies: FleetEnv, env: FleetEnv, forced: np.ndarray, moves: int) -> tuple[np.ndarray, list]:
    """The fleet's ``r_info`` summed over ``moves`` moves from ``env``'s state (reward units), ``(n_envs · K,)``, and the
    samples of each move: ``[(frame, (n_envs · K, n_auv, 3) cells), …]``.

    The first move imposes ``forced`` ``(n_envs · K, n_auv)`` (:data:`FREE` AUVs choose by the
    info-greedy score given the imposed ones before them); then every AUV follows info-greedy.
    ``copies`` (``n_envs · K`` environments of ``env``'s fleet and field) is overwritten.
    """
    load_state(copies, env, forced.shape[0] // env.n_envs)
    _, actions = sequential_scores(copies, forced)
    total, samples = np.zeros(forced.shape[0]), []
    for move in range(moves):
        if move:
            actions = copies.candidate_rewards(INFO_ONLY, sequential=True, cfg=information_only(copies.scenario.rewards)).argmax(axis=-1)
        *_, info = copies.step(actions)
        total += info["r_info"].sum(axis=-1)
        samples.append((copies.t, _cells(copies, copies.pos)))
    return total, samples


class SerialEnsemble:
    """The ensemble mean ``(T, L, H, W)`` and anomalies ``(N, T, L, H, W)`` (÷ √(N − 1), float32), updated one sample at a time.

    The serial ensemble square-root filter (Whitaker & Hamill 2002): a sample at cell ``c`` and frame
    ``k`` informs the water cells within ``radius_km`` horizontally and ``radius_m`` in depth at frames
    ``k`` and later (the filters carry increments forward, never back), R-localised as the filters are
    (the error at point ``g`` is ``R / ρ_g``) with a Gaussian taper ``ρ = exp(−½ (d_h / ℓ_h)² − ½ (d_z /
    ℓ_z)²)`` cut at the radii, ``ℓ = radius / (2 √(10/3))`` (the Gaussian of the filters' Gaspari–Cohn,
    Gaspari & Cohn 1999). Per point: ``K_g = cov(g, c) / (σ_c² + R_g)``, mean ``+= K_g d``, anomalies ``−=
    α_g K_g A_c`` with ``α_g = 1 / (1 + √(R_g / (σ_c² + R_g)))``: the variance drops by exactly ``K_g cov(g, c)``,
    so without localisation a set of samples gets the Kalman filter's reduction (tests/env/test_info_fidelity.py).

    Parameters
    ----------
    members
        ``(N, T, L, H, W)`` prior members, °C (NaN on land).
    lon, lat, depth
        The grid's axes (degrees, degrees, m).
    radius_km, radius_m
        Localisation radii (the filter's ``--localization-km`` / ``--localization-m``).
    obs_error
        Observation error standard deviation, °C.
    truth
        ``(T, L, H, W)`` nature run, °C, for :meth:`error_drop` and true innovations; None: prior-only.
    """

    def __init__(self, members: np.ndarray, lon, lat, depth, radius_km: float = 50.0, radius_m: float = 100.0, obs_error: float = 0.1,
                 truth: np.ndarray | None = None):
        members = np.asarray(members, np.float64)
        self.water = np.isfinite(members).all(axis=(0, 1))  # (L, H, W)
        members = np.nan_to_num(members, nan=0.0)
        self.mean = members.mean(axis=0)
        self.anomaly = ((members - self.mean) / np.sqrt(members.shape[0] - 1)).astype(np.float32)
        self.error = None if truth is None else np.where(self.water, self.mean - np.nan_to_num(np.asarray(truth, np.float64)), 0.0)
        self.lon, self.lat, self.depth = (np.asarray(a, float) for a in (lon, lat, depth))
        self.radius_km, self.radius_m, self.R = float(radius_km), float(radius_m), float(obs_error) ** 2

    @classmethod
    def from_tables(cls, tables: InfoTables, grid, water: np.ndarray) -> SerialEnsemble:
        """Prior-only, on a field's EOF anomalies (``tables.anomaly`` ``(T, L, H, W, K)``, already ÷ √(N − 1)) and water
        ``(L, H, W)``, with the tables' radii and observation error."""
        out = cls.__new__(cls)
        out.anomaly = np.ascontiguousarray(np.moveaxis(tables.anomaly, -1, 0))
        out.water, out.mean, out.error = np.asarray(water, bool), None, None
        out.lon, out.lat, out.depth = grid.lon, grid.lat, grid.depth
        out.radius_km, out.radius_m, out.R = float(tables.radius_km), float(tables.radius_m), float(tables.R)
        return out

    def copy(self) -> SerialEnsemble:
        """An independent copy of the state (anomalies, mean, error); the grid is shared."""
        out = copy.copy(self)
        out.anomaly = self.anomaly.copy()
        out.mean, out.error = (None if a is None else a.copy() for a in (self.mean, self.error))
        return out

    def _box(self, cells: np.ndarray) -> tuple[slice, slice, slice]:
        """Layers, rows and columns covering the localisation support of every cell ``(C, 3)`` (z, y, x)."""
        dy = float(np.diff(self.lat).mean()) * KM_PER_DEG if self.lat.size > 1 else np.inf
        dx = (float(np.diff(self.lon).mean()) if self.lon.size > 1 else np.inf) * KM_PER_DEG * np.cos(np.deg2rad(self.lat)).min()
        near = np.abs(self.depth[:, None] - self.depth[cells[:, 0]][None, :]) <= self.radius_m
        layers = np.flatnonzero(near.any(axis=1))
        hy, hx = (int(min(np.floor(self.radius_km / d), n)) for d, n in ((dy, self.lat.size), (dx, self.lon.size)))
        y0, y1 = max(cells[:, 1].min() - hy, 0), min(cells[:, 1].max() + hy + 1, self.lat.size)
        x0, x1 = max(cells[:, 2].min() - hx, 0), min(cells[:, 2].max() + hx + 1, self.lon.size)
        return slice(layers[0], layers[-1] + 1), slice(y0, y1), slice(x0, x1)

    def _taper(self, cells: np.ndarray, box) -> np.ndarray:
        """``(C, nz, ny, nx)``: the Gaussian taper between each cell and the box's water cells (0 beyond the radii)."""
        z, y, x = (np.arange(s.start, s.stop) for s in box)
        lat_c, lon_c, dep_c = self.lat[cells[:, 1]], self.lon[cells[:, 2]], self.depth[cells[:, 0]]
        north = (self.lat[y][None, :] - lat_c[:, None]) * KM_PER_DEG  # [C, ny]
        coslat = np.cos(np.deg2rad(0.5 * (self.lat[y][None, :] + lat_c[:, None])))
        east = (self.lon[x][None, None, :] - lon_c[:, None, None]) * KM_PER_DEG * coslat[:, :, None]  # [C, ny, nx]
        horizontal = np.hypot(east, north[:, :, None])
        vertical = self.depth[z][None, :] - dep_c[:, None]  # [C, nz]
        lh, lz = self.radius_km / GC_TO_GAUSSIAN, self.radius_m / GC_TO_GAUSSIAN
        rho = np.exp(-0.5 * (horizontal / lh) ** 2)[:, None] * np.exp(-0.5 * (vertical / lz) ** 2)[:, :, None, None]
        inside = (horizontal <= self.radius_km)[:, None] & (np.abs(vertical) <= self.radius_m)[:, :, None, None]
        return np.where(inside & self.water[box][None], rho, 0.0)

    def _gains(self, cells: np.ndarray, frame: int):
        """Per cell ``(C, 3)`` at ``frame``: the box, its anomalies ``(N, F, S)``, the point anomalies ``(C, N)``, their
        variance ``(C,)``, the covariances ``(C, F, S)`` and the R-localised gains ``(C, F, S)`` (F frames from ``frame`` on)."""
        box = self._box(cells)
        local = self.anomaly[(slice(None), slice(frame, None)) + box]
        local = local.reshape(local.shape[:2] + (-1,)).astype(np.float64)
        point = self.anomaly[:, frame, cells[:, 0], cells[:, 1], cells[:, 2]].T.astype(np.float64)  # [C, N]
        var = np.einsum("cn,cn->c", point, point)
        cov = np.einsum("cn,nfs->cfs", point, local)
        rho = self._taper(cells, box).reshape(cells.shape[0], 1, -1)
        gain = rho * cov / (rho * var[:, None, None] + self.R)  # = cov / (σ² + R / ρ), 0 where ρ = 0
        return box, local, point, var, cov, gain, rho

    def variance_drop(self, cells: np.ndarray, frame: int) -> np.ndarray:
        """``(C,)`` °C²: the drop of the error variance summed over the water and the frames from ``frame`` on, of one
        sample at each cell ``(C, 3)`` (z, y, x) alone, given the samples assimilated so far."""
        _, _, _, _, cov, gain, _ = self._gains(np.asarray(cells, np.intp), frame)
        return np.einsum("cfs,cfs->c", gain, cov)

    def innovation(self, cells: np.ndarray, frame: int) -> np.ndarray:
        """``(C,)``: truth − mean at the cells (the true innovation without observation noise), °C."""
        cells = np.asarray(cells, np.intp)
        return -self.error[frame, cells[:, 0], cells[:, 1], cells[:, 2]]

    def error_drop(self, cells: np.ndarray, frame: int) -> np.ndarray:
        """``(C,)`` °C²: the drop of the mean's squared error against the truth, summed over the water and the frames from
        ``frame`` on, when the true value at each cell ``(C, 3)`` is assimilated alone."""
        cells = np.asarray(cells, np.intp)
        box, *_, gain, _ = self._gains(cells, frame)
        error = self.error[(slice(frame, None),) + box].reshape(1, gain.shape[1], -1)
        step = gain * self.innovation(cells, frame)[:, None, None]
        return -np.einsum("cfs,cfs->c", step, 2.0 * error + step)

    def assimilate(self, cell, frame: int, innovation: float | None = None) -> float:
        """Update the mean (and the error) and the anomalies with one sample at ``cell`` (z, y, x) and ``frame``; return the
        drop of the summed variance it brought (°C², :meth:`variance_drop` before the update).

        ``innovation`` (value − mean at the cell, °C) defaults to the true one; without a truth only the
        anomalies change (the variance does not depend on the value).
        """
        cells = np.asarray(cell, np.intp).reshape(1, 3)
        box, local, point, var, cov, gain, rho = self._gains(cells, frame)
        d = self.innovation(cells, frame)[0] if innovation is None and self.error is not None else innovation
        r_local = self.R / np.maximum(rho, 1e-300)  # where ρ = 0 the gain is 0 and nothing changes
        alpha = 1.0 / (1.0 + np.sqrt(r_local / (var[0] + r_local)))
        target = (slice(None), slice(frame, None)) + box
        shape = self.anomaly[target].shape
        self.anomaly[target] = (local - (alpha * gain)[0][None] * point[0][:, None, None]).reshape(shape)
        if d is not None and self.mean is not None:
            step = (gain[0] * d).reshape(shape[1:])
            self.mean[(slice(frame, None),) + box] += step
            if self.error is not None:
                self.error[(slice(frame, None),) + box] += step
        return float(np.einsum("fs,fs->", gain[0], cov[0]))
