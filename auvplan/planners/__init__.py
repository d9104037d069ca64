"""Planners: one interface (``reset(env)``, ``act(env, obs) -> actions``) for every strategy.

``random`` (the paper's random sampling), ``lawnmower`` (a boustrophedon survey), ``greedy``
(myopic best immediate reward), ``info-greedy`` (sequential greedy on the ensemble's
value of information, ``r_info``), ``info-rollout`` (a policy-improvement rollout of info-greedy)
and ``learned`` (a trained checkpoint). Any planner works with
any scenario. Each class declares what it needs: ``sampling``, the sampling term it optimises
(``"info"`` needs a field with the ensemble tables; None: the scenario's own). :func:`choose`
is the one factory that the plan and cycle steps and the Python API use.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass, field
from pathlib import Path

from auvplan import choices
from auvplan.errors import ConfigError, planner_spelled
from auvplan.planners.base import Planner, Rollout, rollout

BASELINES: dict[str, type] = {name: choices.imported(path) for name, path in choices.PLANNERS.items()}


@dataclass(frozen=True)
class Choice:
    """A planner as a user chose it — a baseline by name or a learned policy's checkpoint — and what it needs.

    Attributes
    ----------
    name
        The baseline's name in :data:`BASELINES`, or ``"learned"``.
    label
        What the outputs call it: the name, a learned policy's agent (e.g. GE-D3QN), or e.g. ``"GE-D3QN (info) + rollout"``
        for a baseline that improves a learned policy (the reward the policy was trained on in brackets).
    checkpoint
        The checkpoint file a learned policy is read from (a run folder resolved to its best.pt), else None.
    sampling
        The sampling term the planner optimises (``"info"``, ``"gradient"`` or a mix); None: the scenario's.
    run_seed
        A learned policy's training seed, else None.
    """

    name: str
    label: str
    checkpoint: Path | None = None
    sampling: str | None = None
    run_seed: int | None = None
    options: dict = field(default_factory=dict)

    def sampling_of(self, scenario) -> str:
        """The sampling term optimised on ``scenario``."""
        return self.sampling or scenario.rewards.sampling

    def needs_ensemble(self, scenario) -> bool:
        """Whether planning on ``scenario`` needs the ensemble tables of ``r_info`` in the field."""
        return "info" in self.sampling_of(scenario)

    def build(self, env, seed: int, device: str = "cpu") -> Planner:
        """The planner for ``env`` (a :class:`~auvplan.env.FleetEnv`)."""
        if self.checkpoint is None:
            return BASELINES[self.name](seed=seed, **self.options)
        from auvplan.agents.trainer import resolve_device  # imports torch only when needed
        from auvplan.planners.learned import LearnedPlanner

        policy = LearnedPlanner(self.checkpoint, env, resolve_device(device))
        if self.name == "learned":
            return policy
        from auvplan.planners.info_rollout import LearnedBase

        return BASELINES[self.name](seed=seed, base=LearnedBase(policy), **self.options)


def choose(planner: str | None, checkpoint: str | Path | None, **options) -> Choice:
    """A baseline's name, a checkpoint (a run folder or a ``.pt`` file), or both where the baseline improves a policy
    (``improves_policy``: info-rollout rolls out the checkpoint's policy instead of info-greedy), checked now: an
    unknown name or a missing or damaged checkpoint is refused before anything runs. ``options`` go to the baseline."""
    if checkpoint is None and planner is None:
        raise ConfigError.naming("give {planner} or {checkpoint} (both for {rollout}: the rollout of a learned policy)",
                                 rollout=planner_spelled("info-rollout"))
    cls = baseline(planner) if planner is not None else None
    if cls is not None:
        unknown = sorted(set(options) - set(inspect.signature(cls).parameters) - {"base"})
        if unknown or "base" in options:
            raise ConfigError.naming("{option}: not an option of {planner}", option=_option((unknown or ["base"])[0]),
                                     planner=planner_spelled(planner))
    if checkpoint is None:
        return Choice(planner, planner, sampling=getattr(cls, "sampling", None), options=options)
    if cls is not None and not getattr(cls, "improves_policy", False):
        raise ConfigError.naming(f"{{checkpoint}}: {{planner}} does not take a policy; give one of the two "
                                 f"(only {', '.join(n for n, c in BASELINES.items() if getattr(c, 'improves_policy', False))} takes both)",
                                 planner=planner_spelled(planner))
    if cls is None and options:
        raise ConfigError.naming("{option}: not an option of {checkpoint}", option=_option(sorted(options)[0]))
    from auvplan.planners.learned import describe  # imports torch only when needed

    path, agent, sampling, seed = describe(checkpoint)
    if cls is None:
        return Choice("learned", agent, path, sampling, seed)
    label = f"{agent} ({sampling or 'gradient'}) + rollout" + (" with info-greedy" if options.get("with_info_greedy") else "")
    return Choice(planner, label, path, cls.sampling, seed, options)  # named by what it learned


def _option(option: str) -> tuple[str, str]:
    """How the command line and the Python API name a planner option: ``--with-info-greedy``, ``planner_options['with_info_greedy']``."""
    return "--" + option.replace("_", "-"), f"planner_options[{option!r}]"


def baseline(name: str | None) -> type:
    """The class of the baseline planner called ``name`` in :data:`BASELINES`, or a :class:`ConfigError`."""
    if name not in BASELINES:
        raise ConfigError(f"planner: unknown planner '{name}' (known: {', '.join(BASELINES)})")
    return BASELINES[name]


__all__ = ["BASELINES", "Choice", "Planner", "Rollout", "baseline", "choose", "rollout"]
