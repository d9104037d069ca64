"""A BenchMARL task of the fleet: MAPPO and IQL with BenchMARL's own configs, small observations.

``FleetTask.TABLE4.get_task(config={"field": "field.nc", "scenario": "examples/scenarios/table4.yaml"})``
is a BenchMARL task over TorchRL's ``PettingZooWrapper`` of ``parallel_env(..., observation="local")``:
one group ``auv`` of five agents, discrete actions with the adapter's masks, no global state
(``return_state=False``: the field stays out of every step), and the patch flattened for BenchMARL's
MLP (``(3, 5, 5, 5)`` → 375: its models take one feature dimension). The experiment uses BenchMARL's
yaml defaults with the sizes a 2-core machine can take; the one that matters is
``off_policy_memory_size``: BenchMARL's default of 10⁶ transitions would be 18 GiB even with the
small observation (19 KiB a transition), so IQL gets 20,000.

Needs benchmarl (a venv of its own with torch==2.13.0; ``pip install benchmarl`` then ``pip install -e '.[marl]'``;
run it from the repository root, as below)::

    python -m experiments.benchmarl_task --algorithm mappo --frames 1200
    python -m experiments.benchmarl_task --algorithm iql --frames 1200

Prints the frames trained, the wall time and the process's peak memory (max RSS).
"""

from __future__ import annotations

import argparse
import resource
import tempfile
import time
from pathlib import Path

from benchmarl.environments.common import Task
from benchmarl.environments.pettingzoo.common import PettingZooClass
from torchrl.envs import FlattenObservation
from torchrl.envs.libs.pettingzoo import PettingZooWrapper

from experiments.common import SCENARIO, demo_field


class FleetClass(PettingZooClass):
    """The adapter's PettingZoo environment for BenchMARL; ``config``: ``field`` and ``scenario`` paths."""

    def get_env_fun(self, num_envs, continuous_actions, seed, device):
        from auvplan.env import Scenario
        from auvplan.env.pettingzoo import parallel_env
        from auvplan.loaders import load_field

        field, scenario = load_field(self.config["field"]), Scenario.from_yaml(self.config["scenario"])
        return lambda: PettingZooWrapper(parallel_env(field, scenario, seed=seed, observation="local"), categorical_actions=True,
                                         return_state=False, device=device)

    def supports_continuous_actions(self) -> bool:
        return False

    def supports_discrete_actions(self) -> bool:
        return True

    def has_state(self) -> bool:
        return False

    def has_render(self, env) -> bool:
        return False

    def max_steps(self, env) -> int:
        return env._env.fleet.steps

    def get_env_transforms(self, env):
        local = [(group, "observation", "observation", "local") for group in self.group_map(env)]
        return [FlattenObservation(-4, -1, in_keys=local)]

    @staticmethod
    def env_name() -> str:
        return "auvplan"


class FleetTask(Task):
    """The fleet's tasks: Table 4's (the paths in the config choose the field and the scenario)."""

    TABLE4 = None

    @staticmethod
    def associated_class():
        return FleetClass


def experiment(algorithm: str, field: Path, frames: int, folder: Path, seed: int = 0):
    """A BenchMARL ``Experiment`` of ``algorithm`` (mappo or iql) on Table 4, ``frames`` frames in batches of 400."""
    from benchmarl.algorithms import IqlConfig, MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig

    config = ExperimentConfig.get_from_yaml()
    config.max_n_frames, config.loggers, config.render, config.evaluation, config.create_json = frames, [], False, False, False
    config.save_folder, config.checkpoint_at_end, config.checkpoint_interval = str(folder), False, 0
    config.on_policy_collected_frames_per_batch = config.off_policy_collected_frames_per_batch = 400
    config.on_policy_n_envs_per_worker = config.off_policy_n_envs_per_worker = 2
    config.on_policy_minibatch_size, config.on_policy_n_minibatch_iters = 100, 4
    config.off_policy_n_optimizer_steps, config.off_policy_train_batch_size = 50, 64
    config.off_policy_memory_size = 20_000  # the default 10⁶ would be 18 GiB of 19 KiB transitions
    config.lr, config.gamma = 5e-4, 0.9
    task = FleetTask.TABLE4.get_task(config={"field": str(field), "scenario": str(SCENARIO)})
    algorithm_config = (MappoConfig if algorithm == "mappo" else IqlConfig).get_from_yaml()
    return Experiment(task=task, algorithm_config=algorithm_config, model_config=MlpConfig.get_from_yaml(),
                      critic_model_config=MlpConfig.get_from_yaml(), seed=seed, config=config)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algorithm", choices=("mappo", "iql"), required=True)
    parser.add_argument("--frames", type=int, default=1200)
    parser.add_argument("--field", type=Path, help="a field.nc (default: the demo field, made anew)")
    args = parser.parse_args()
    import torch

    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory(prefix="auvplan-benchmarl-") as tmp:
        field = args.field
        if field is None:
            made, _ = demo_field()
            field = Path(tmp) / "field.nc"
            made.to_netcdf(field)
        start = time.perf_counter()
        run = experiment(args.algorithm, field, args.frames, Path(tmp))
        run.run()
        wall = time.perf_counter() - start
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**10
    print(f"BenchMARL {args.algorithm}: {run.total_frames} frames in {wall:.0f} s; peak memory {peak:.0f} MiB")


if __name__ == "__main__":
    main()
