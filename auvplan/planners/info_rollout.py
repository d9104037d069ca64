"""Non-myopic planning without learning: a policy-improvement rollout on top of info-greedy
(Bertsekas' multiagent rollout, with the fleet's information as the objective) — or on top of a
learned policy (``auvplan plan --planner info-rollout --checkpoint RUN``).

Its base policy is info-greedy on the environment's ``r_info`` (info-greedy's ``score="reward"``,
fast enough to roll out ``n_auv · K`` fleets per step), or a trained checkpoint's greedy policy
(:class:`LearnedBase`: its Q-values rank the candidates, its recurrent state is carried into the copies).

At every step each AUV in turn (the AUVs before it keep the moves they just chose, those after
it act as the base policy) takes its ``candidates`` best moves by the base policy's preference (info-greedy's
score, or the Q-values), rolls the whole fleet forward with the base policy from each of them on copies of the
environment — the ``K`` candidates as ``K`` environments stepped together (:meth:`FleetEnv.resized`), the memory of
samples copied into them — over the current move and ``horizon`` more, and keeps the candidate
whose rollout earns the most information: by default (``score="serial"``) the exact drop of the error
variance that the rollout's samples bring in turn under the serial square-root update, given the
episode's samples so far; with ``score="reward"`` the sum of ``r_info`` over the AUVs and the rollout's
moves. The base policy's own move is always the first candidate and wins ties, so with the
horizon reaching the window's end the plan's information (by that score) is at least the base policy's; with a
shorter horizon it is a truncated rollout (the usual approximation). Needs a field prepped with
``--ensemble``.

Cost: per step, ``n_auv`` rollouts of ``horizon + 1`` moves on ``K`` environments, so about
``n_auv · K · (horizon + 1)`` base-policy moves of the fleet per step.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from auvplan.da.serial import SerialEnsemble
from auvplan.env import FleetEnv
from auvplan.env.kinematics import N_ACTIONS
from auvplan.errors import ConfigError, planner_spelled
from auvplan.planners.info_greedy import INFO_ONLY, NO_SAMPLING, cells_of, checked_score, information_only, serial_ensembles

DEFAULT_HORIZON = 4  # moves looked ahead after the current one
DEFAULT_CANDIDATES = 4  # moves tried per AUV and step
FREE = -1  # in a ``forced`` array: the AUV chooses by the base policy


class InfoGreedyBase:
    """info-greedy (on ``r_info``) as the rollout's base policy: sequential, so the AUVs after an imposed one react to it."""

    label = None  # the rollout keeps its own name

    def start(self, env: FleetEnv) -> None:
        """Nothing to carry between steps."""

    def observe(self, env: FleetEnv, obs: dict) -> None:
        """Nothing to read from the observation."""

    def preferences(self, env: FleetEnv, chosen: np.ndarray) -> np.ndarray:
        """``(n_envs, n_auv, 81)``: info-greedy's scores given the moves ``chosen`` so far (:func:`sequential_scores`)."""
        return sequential_scores(env, chosen)[0]

    def first_moves(self, copies: FleetEnv, forced: np.ndarray) -> np.ndarray:
        """The rollout's first move: ``forced``, the free AUVs by info-greedy given the imposed ones before them."""
        return sequential_scores(copies, forced)[1]

    def next_moves(self, copies: FleetEnv, obs: dict) -> np.ndarray:
        """Info-greedy's moves of every AUV of the copies."""
        return copies.candidate_rewards(INFO_ONLY, sequential=True, cfg=information_only(copies.scenario.rewards)).argmax(axis=-1)

    def advance(self) -> None:
        """Nothing to carry to the next step."""


class LearnedBase:
    """A trained policy (:class:`~auvplan.planners.learned.LearnedPlanner`) as the rollout's base policy.

    At each real step the network reads the observation once: its Q-values (the checkpoint's mask applied)
    rank each AUV's candidates and give the free AUVs' first moves; the recurrent state it reaches is copied
    into the rollout's environments, which step it on their own observations, and kept for the next step.
    """

    def __init__(self, planner):
        self.planner = planner
        self.label = "learned + rollout"  # the rollout planner's name (a LearnedPlanner's is "learned")
        self._q, self._hidden, self._copied = None, None, None

    def start(self, env: FleetEnv) -> None:
        self.planner.reset(env)

    def observe(self, env: FleetEnv, obs: dict) -> None:
        """The Q-values ``(n_envs, n_auv, 81)`` at ``obs`` (−inf where masked) and the recurrent state after it."""
        self._q, self._hidden = self._q_values(env, obs, self.planner.hidden)

    def preferences(self, env: FleetEnv, chosen: np.ndarray) -> np.ndarray:
        return self._q

    def first_moves(self, copies: FleetEnv, forced: np.ndarray) -> np.ndarray:
        repeats = forced.shape[0] // self._q.shape[0]
        self._copied = _repeated(self._hidden, repeats, self._q.shape[1])
        return np.where(forced == FREE, np.repeat(self._q.argmax(axis=-1), repeats, axis=0), forced)

    def next_moves(self, copies: FleetEnv, obs: dict) -> np.ndarray:
        q, self._copied = self._q_values(copies, obs, self._copied)
        return q.argmax(axis=-1)

    def advance(self) -> None:
        self.planner.hidden = self._hidden

    def _q_values(self, env: FleetEnv, obs: dict, hidden):
        import torch  # only a learned base needs it

        with torch.no_grad():
            q, hidden = self.planner.net.step(self.planner.features, obs, hidden)
        q = q.float().cpu().numpy().reshape(env.n_envs, env.n_auv, -1)
        if self.planner.masked:
            q = np.where(env.action_mask().reshape(q.shape), q, -np.inf)
        return q, hidden


def _repeated(hidden, repeats: int, n_auv: int):
    """A recurrent state ``(layers, n_envs · n_auv, H)`` (or an LSTM's pair, or None) with each environment ``repeats`` times."""
    if hidden is None:
        return None
    if isinstance(hidden, tuple):
        return tuple(_repeated(h, repeats, n_auv) for h in hidden)
    layers, n, width = hidden.shape
    return hidden.reshape(layers, n // n_auv, n_auv, width).repeat_interleave(repeats, dim=1).reshape(layers, -1, width)


class InfoRolloutPlanner:
    """Policy-improvement rollout of info-greedy, or of a learned policy.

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
        What a rollout earns: ``"serial"`` (the default), the exact drop of the error variance of the rollout's
        samples in turn by the serial square-root update (:class:`SerialEnsemble`) on the field's EOF tables, given
        the episode's samples so far (one environment only); ``"reward"``, the sum of the environment's ``r_info``.
        The candidates and the continuations are the base policy's either way. In expectation over twin truths on 12
        unseen oceans ``"serial"`` took 94 % of the oracle's gain over random, ``"reward"`` 83 % (docs/history/serial-score-default.md).
    base
        The base policy: :class:`InfoGreedyBase` (the default) or a :class:`LearnedBase`.
    """

    name = "info-rollout"
    sampling = "info"  # the sampling term it optimises (None: the scenario's)
    improves_policy = True  # ``--checkpoint`` beside ``--planner info-rollout``: the checkpoint's policy is the base

    def __init__(self, seed: int | None = None, horizon: int = DEFAULT_HORIZON, candidates: int = DEFAULT_CANDIDATES, score: str = "serial",
                 base: InfoGreedyBase | LearnedBase | None = None, with_info_greedy: bool = False):
        del seed  # deterministic
        self.horizon, self.candidates = _checked(horizon, "horizon", 0, None), _checked(candidates, "candidates", 1, N_ACTIONS)
        self.score = checked_score(score)
        self.base = base or InfoGreedyBase()
        if with_info_greedy and isinstance(self.base, InfoGreedyBase):
            raise ConfigError("--with-info-greedy: only with --checkpoint (info-rollout's own base policy is info-greedy already)")
        self.bases = (self.base, InfoGreedyBase()) if with_info_greedy else (self.base,)
        self.name = self.base.label or type(self).name
        self._copies: FleetEnv | None = None
        self._serial: SerialEnsemble | None = None
        self.on_auv: Callable[[int], None] | None = None  # called with i once AUV i's move is chosen (progress; see rollout)

    def reset(self, env: FleetEnv) -> None:
        if env.memory is None:
            raise ConfigError.naming("{planner} needs a field prepped with {ensemble}", planner=planner_spelled("info-rollout"))
        if self.horizon > env.steps - 1:
            raise ConfigError(f"--horizon: {self.horizon} moves after the first go past the window's {env.steps} moves "
                              f"(at most {env.steps - 1})")
        env.score_info = True  # report r_info in the paths even when the scenario samples the gradient
        self._copies = env.resized(env.n_envs * self.candidates, serial_info=False)  # the copies' samples are copied into their memory
        self._copies.score_info = True
        if self.score == "serial":
            if env.n_envs != 1:
                raise ConfigError("info-rollout: score 'serial' plans one environment")
            self._serial = serial_ensembles(env)[0]
        for base in self.bases:
            base.start(env)

    def act(self, env: FleetEnv, obs: dict[str, np.ndarray]) -> np.ndarray:
        """``(n_envs, n_auv)`` actions: each AUV's best candidate by its rollout's information (of all the bases' candidates)."""
        E, A = env.n_envs, env.n_auv
        moves = min(self.horizon, env.steps - env.t - 1) + 1  # the current move and the ones after it, within the window
        chosen = np.full((E, A), FREE)
        for base in self.bases:
            base.observe(env, obs)
        for i in range(A):
            values, tried = zip(*(self._candidates(env, chosen, i, moves, base) for base in self.bases))
            value, tried = np.concatenate(values, axis=1), np.concatenate(tried, axis=1)  # [E, B·K]; column 0 the first base's move
            chosen[:, i] = tried[np.arange(E), _best(value)]
            if self.on_auv is not None:
                self.on_auv(i)
        for base in self.bases:
            base.advance()
        if self._serial is not None:
            arrival = env.transition(env.pos, env.heading, chosen, env.t)["pos"]
            _serial_value(self._serial, [(env.t + 1, cells_of(env, arrival)[0])])  # the real samples of this step
        return chosen

    def _candidates(self, env: FleetEnv, chosen: np.ndarray, i: int, moves: int, base) -> tuple[np.ndarray, np.ndarray]:
        """AUV ``i``'s ``K`` best moves by ``base``'s preference given the moves ``chosen`` before it, ``(n_envs, K)`` (the base's
        own move first), and the information of ``base``'s rollout from each, ``(n_envs, K)`` (−inf for a masked move)."""
        E, K = env.n_envs, self.candidates
        preference = base.preferences(env, chosen)[:, i]  # [E, 81]
        tried = np.argsort(-preference, axis=-1, kind="stable")[:, :K]  # [E, K]; tried[:, 0] is the base policy's move
        forced = np.repeat(chosen, K, axis=0)  # [E·K, A]: the AUVs before i as chosen, i a candidate, the others free
        forced[:, i] = tried.ravel()
        value, samples = rollout_information(self._copies, env, forced, moves, base)
        if self._serial is not None:
            value = np.array([_serial_value(self._serial.copy(), [(f, cells[k]) for f, cells in samples]) for k in range(E * K)])
        value = np.where(np.isfinite(np.take_along_axis(preference, tried, axis=-1)).ravel(), value, -np.inf)  # masked moves lose
        return value.reshape(E, K), tried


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
    copies.memory.post[:, :count] = np.repeat(env.memory.post[:, :count], repeats, axis=0)
    copies.memory.count = count


def rollout_information(copies: FleetEnv, env: FleetEnv, forced: np.ndarray, moves: int,
                        base: InfoGreedyBase | LearnedBase | None = None) -> tuple[np.ndarray, list]:
    """The fleet's ``r_info`` summed over ``moves`` moves from ``env``'s state (reward units), ``(n_envs · K,)``, and the
    samples of each move: ``[(frame, (n_envs · K, n_auv, 3) cells), …]``.

    The first move imposes ``forced`` ``(n_envs · K, n_auv)`` (:data:`FREE` AUVs choose by the base
    policy, default info-greedy given the imposed ones before them); then every AUV follows the base policy.
    ``copies`` (``n_envs · K`` environments of ``env``'s fleet and field) is overwritten.
    """
    base = base or InfoGreedyBase()
    load_state(copies, env, forced.shape[0] // env.n_envs)
    actions = base.first_moves(copies, forced)
    total, samples = np.zeros(forced.shape[0]), []
    for move in range(moves):
        obs, _, _, _, info = copies.step(actions)
        total += info["r_info"].sum(axis=-1)
        samples.append((copies.t, cells_of(copies, copies.pos)))
        if move + 1 < moves:
            actions = base.next_moves(copies, obs)
    return total, samples
