"""Environment agent-steps per second, vectorised against a per-agent loop.

A paper-size field (32 layers × 51 × 51 at 0.1°, 21 frames, currents, the ensemble tables of
``r_info`` from 16 members) from the synthetic ocean, the scenario-3 obstacles with five AUVs,
random actions. The vectorised run steps 256 environments at once, with the paper's sampling
reward (``gradient``) and with ``sampling: info`` (issue #13); the reference steps one
environment with a Python loop over the AUVs, calling the same library functions on one AUV
at a time. Both are checked to give the same rewards (gradient) before timing.

    .venv/bin/python benchmarks/env.py

Targets: ≥ 200,000 agent-steps/s (gradient), ≥ 100,000 (info), ≥ 20× the reference. The info rate is that of
warm support tables (``r_info`` fills a cell's the first time a sample reaches it, ~1 ms); the first run's rate is printed too.
Last, the exact ``r_info`` (``rewards.info_score: serial``) against the tables' at 8 environments (cpu.yaml's ``n_envs``).
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from auvplan.env import FleetEnv, Scenario, kinematics, rewards
from auvplan.env.info import info_variables
from auvplan.ocean.field import build_field
from auvplan.ocean.frames import frame_times
from auvplan.ocean.synth import SynthConfig, simulate

SCENARIO = Path(__file__).parents[1] / "examples" / "scenarios" / "scenario3.yaml"
N_ENVS = 256
SERIAL_ENVS = 8  # cpu.yaml's n_envs


def paper_field():
    ocean = simulate(SynthConfig(resolution=0.1, members=16))
    temp = ocean.forecast.temp
    field = build_field(temp, frame_times(temp.time.values[0], 21, pd.Timedelta("6h")), (ocean.currents.u, ocean.currents.v))
    tic = time.perf_counter()
    field = field.assign(info_variables(ocean.ensemble.temp, field))
    print(f"ensemble tables (16 members, {field.sizes['mode']} modes): {time.perf_counter() - tic:.1f} s, "
          f"{(field.info_anomaly.nbytes + field.info_gain.nbytes) / 2**20:.0f} MiB")
    return field


def reference_step(env: FleetEnv, actions: np.ndarray) -> np.ndarray:
    """One step of a single environment, one AUV at a time; returns the rewards ``(n_auv,)``."""
    t, new_pos, headings, currents, flags = env.t, [], [], [], []
    for i in range(env.n_auv):
        pos = env.pos[0, i]
        pitch, turn = kinematics.decode(actions[i : i + 1])
        heading = kinematics.wrap_angle(env.heading[0, i : i + 1] + turn)
        current = env._current_at(pos[None], t)
        move = kinematics.displacement_km(env.scenario.fleet.speed_kmh, pitch, heading, current, env.dt_h)
        target = pos[None] + env._km_to_index(move, pos[None])
        out = ~env.obstacles.inside_region(target)
        hit = env.obstacles.segment_blocked(pos[None], target, t * env.dt_h, env.dt_h)
        new_pos.append(np.where((out | hit)[:, None], pos[None], target)[0])
        headings.append(heading[0])
        currents.append(current)
        flags.append((hit[0], out[0]))
        env.pitch[0, i] = pitch[0]
    env.pos[0] = np.array(new_pos)
    env.heading[0] = np.array(headings)
    env.t = t + 1
    reward = np.empty(env.n_auv)
    pairwise = env.grid.km_between(env.pos[0][:, None, :], env.pos[0][None, :, :])
    for i in range(env.n_auv):
        hit, out = flags[i]
        move = {"pos": env.pos[0, i], "heading": env.heading[0, i], "current": tuple(c[0] for c in currents[i]),
                "collided": hit, "out_of_range": out}
        parts = rewards.parts(env.arrival(move, env.t, pairwise[i], ~np.eye(env.n_auv, dtype=bool)[i]), env.scenario.rewards)
        reward[i] = rewards.combine(parts, env.term_weights, env.scenario.rewards.current_factor)
        env.local_patches(env.pos[0, i], env.t)
    return reward


def run_vectorised(env: FleetEnv, actions: np.ndarray) -> tuple[float, np.ndarray]:
    env.reset()
    start = time.perf_counter()
    reward = [env.step(a)[1] for a in actions]
    return time.perf_counter() - start, np.array(reward)


def run_reference(env: FleetEnv, actions: np.ndarray) -> tuple[float, np.ndarray]:
    env.reset()
    start = time.perf_counter()
    reward = [reference_step(env, a[0]) for a in actions]
    return time.perf_counter() - start, np.array(reward)


def serial_info_rates(field, scenario: Scenario, actions: np.ndarray) -> None:
    """``rewards.info_score: serial`` against the tables' ``r_info`` at ``actions``' number of environments (cpu.yaml's
    ``n_envs``): each environment keeps its own anomaly field, so the exact reward is for few environments."""
    rates = {}
    for score in ("tables", "serial"):
        env = FleetEnv(field, replace(scenario, rewards=replace(scenario.rewards, sampling="info", info_score=score)), n_envs=actions.shape[1])
        run_vectorised(env, actions[:2])  # warm-up: compiles, fills the tables' cells, allocates the anomalies
        seconds, _ = min((run_vectorised(env, actions) for _ in range(3)), key=lambda r: r[0])
        rates[score] = actions.shape[0] * actions.shape[1] * scenario.n_auv / seconds
    state = env.serial_info.state
    print(f"info, {actions.shape[1]} envs: tables {rates['tables']:,.0f}, serial (exact) {rates['serial']:,.0f} agent-steps/s "
          f"({rates['serial'] / rates['tables']:.2f}×; serial keeps {state.nbytes / state.shape[0] / 2**20:.0f} MiB of anomalies per env, "
          f"each reset copies them)")


def main() -> None:
    field = paper_field()
    scenario = Scenario.from_yaml(SCENARIO)
    rng = np.random.default_rng(0)
    steps = 20
    actions = rng.integers(0, kinematics.N_ACTIONS, (steps, N_ENVS, scenario.n_auv))

    single = FleetEnv(field.drop_vars(["info_anomaly", "info_gain"]), scenario, n_envs=1)
    _, check_vec = run_vectorised(single, actions[:, :1])
    _, check_ref = run_reference(single, actions[:, :1])
    np.testing.assert_allclose(check_ref, check_vec[:, 0], err_msg="reference and vectorised env disagree")

    env = FleetEnv(field.drop_vars(["info_anomaly", "info_gain"]), scenario, n_envs=N_ENVS)
    print(f"field {field.temp_rg.shape[1:]} (layers, lat, lon), {field.sizes['time']} frames; "
          f"field held once for all envs: {env.observer.padded.nbytes / 2**20:.1f} MiB (global_frames is a view of it, "
          f"shares memory: {np.shares_memory(env.global_frames, env.observer.padded)}); per-env state: "
          f"{(env.pos.nbytes + env.heading.nbytes + env.pitch.nbytes) // N_ENVS} B")
    run_vectorised(env, actions[:2])  # warm-up
    seconds, _ = min((run_vectorised(env, actions) for _ in range(3)), key=lambda r: r[0])
    vectorised = steps * N_ENVS * scenario.n_auv / seconds
    info_env = FleetEnv(field, replace(scenario, rewards=replace(scenario.rewards, sampling="info")), n_envs=N_ENVS)
    cold_seconds, _ = run_vectorised(info_env, actions)  # r_info's support tables are filled cell by cell as samples reach them
    info_seconds, _ = min((run_vectorised(info_env, actions) for _ in range(3)), key=lambda r: r[0])
    info = steps * N_ENVS * scenario.n_auv / info_seconds
    ref_seconds, _ = min((run_reference(single, actions[:, :1]) for _ in range(3)), key=lambda r: r[0])
    reference = steps * scenario.n_auv / ref_seconds
    print(f"vectorised: {N_ENVS} envs × {scenario.n_auv} AUVs: gradient {vectorised:,.0f} agent-steps/s  (target ≥ 200,000), "
          f"info {info:,.0f} agent-steps/s  (target ≥ 100,000)")
    print(f"info, first {steps} steps (filling the support tables of {int(info_env.memory.tables.box_cache(info_env.grid)[1].sum()):,} cells): "
          f"{steps * N_ENVS * scenario.n_auv / cold_seconds:,.0f} agent-steps/s")
    print(f"reference : 1 env, per-AUV Python loop: {reference:,.0f} agent-steps/s")
    serial_info_rates(field, scenario, actions[:, :SERIAL_ENVS])
    print(f"speed-up  : {vectorised / reference:.1f}×  (target ≥ 20×)")


if __name__ == "__main__":
    main()
