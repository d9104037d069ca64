import numpy as np
import pytest

from auvplan.env import FleetEnv
from auvplan.env.kinematics import STRAIGHT_ON, action_index
from auvplan.errors import ConfigError
from auvplan.geo import KM_PER_DEG
from tests.env.conftest import N_LAYER, make_field, scenario, varied_field

EAST = {"heading_deg": 0.0}


def one_step(field, starts, actions, **overrides):
    env = FleetEnv(field, scenario(starts, **overrides))
    env.reset()
    return env, *env.step(np.array([actions]))


def test_level_straight_move_covers_42_km(field):
    env, _, reward, terminated, truncated, info = one_step(field, [[112.5, 18.0, 5]], [STRAIGHT_ON], fleet=EAST)
    assert info["distance_km"][0, 0] == pytest.approx(42.0)
    assert info["ground_speed_kmh"][0, 0] == pytest.approx(7.0)
    assert info["lon"][0, 0] == pytest.approx(112.5 + 42.0 / (KM_PER_DEG * np.cos(np.deg2rad(18.0))))
    assert info["lat"][0, 0] == pytest.approx(18.0) and info["layer"][0, 0] == pytest.approx(5.0)
    assert not terminated.any() and not truncated.any() and not info["collided"].any()


def test_current_adds_u_dt():
    field = make_field(u=0.5, v=-0.25)
    *_, info = one_step(field, [[112.5, 18.0, 5]], [STRAIGHT_ON], fleet=EAST, currents=True)
    east_km, north_km = 42.0 + 0.5 * 3.6 * 6, -0.25 * 3.6 * 6
    assert info["lat"][0, 0] == pytest.approx(18.0 + north_km / KM_PER_DEG)
    assert info["lon"][0, 0] == pytest.approx(112.5 + east_km / (KM_PER_DEG * np.cos(np.deg2rad(18.0))), abs=1e-3)
    assert info["distance_km"][0, 0] == pytest.approx(np.hypot(east_km, north_km))
    assert info["r_cur"][0, 0] == pytest.approx(0.5 / np.hypot(0.5, 0.25))


def test_currents_off_ignores_the_field_currents():
    field = make_field(u=0.5)
    *_, info = one_step(field, [[112.5, 18.0, 5]], [STRAIGHT_ON], fleet=EAST)
    assert info["distance_km"][0, 0] == pytest.approx(42.0) and info["r_cur"][0, 0] == 0.0


def test_pitch_changes_the_layer(field):
    *_, info = one_step(field, [[112.5, 18.0, 3]], [action_index(30.0, 0.0)], fleet=EAST, vertical_cell_km=10.0)
    assert info["layer"][0, 0] == pytest.approx(3.0 + 7 * 0.5 * 6 / 10.0)  # diving: deeper layer
    assert info["depth"][0, 0] == pytest.approx((2.0 + 2.1) * 10.0)
    *_, up = one_step(field, [[112.5, 18.0, 6]], [action_index(-15.0, 0.0)], fleet=EAST)
    assert up["layer"][0, 0] == pytest.approx(6.0 - 7 * np.sin(np.deg2rad(15)) * 6 / (0.1 * KM_PER_DEG))


def test_yaw_turns_relative_to_the_heading(field):
    env = FleetEnv(field, scenario([[113.0, 18.0, 5]], fleet={"heading_deg": 90.0}))
    env.reset()
    *_, info = env.step(np.array([[action_index(0.0, 30.0)]]))
    *_, info = env.step(np.array([[action_index(0.0, 30.0)]]))
    assert info["heading"][0, 0] == pytest.approx(150.0)


def test_reward_is_equation_nine_with_gradient_at_arrival():
    field = make_field(grad_score=2.5, u=0.3)
    _, _, reward, *_, info = one_step(field, [[112.5, 18.0, 5], [113.5, 18.5, 5]], [STRAIGHT_ON] * 2, fleet=EAST, currents=True,
                                     rewards={"d_min_km": 5.0, "k_collab": 0.02})
    assert (info["r_grad"] == 8).all() and info["r_cur"] == pytest.approx(1.0)
    lon, lat = info["lon"][0], info["lat"][0]
    distance = np.hypot((lon[1] - lon[0]) * KM_PER_DEG * np.cos(np.deg2rad(lat.mean())), (lat[1] - lat[0]) * KM_PER_DEG)
    assert info["r_collab"][0, 0] == pytest.approx(0.02 / 2 * distance, rel=1e-6)
    np.testing.assert_allclose(reward, 2 * 8 + info["r_collab"])
    assert info["fleet_reward"][0] == pytest.approx(reward.sum())


def test_out_of_range_stays_put(field):
    _, _, reward, *_, info = one_step(field, [[114.8, 18.0, 5]], [STRAIGHT_ON], fleet=EAST)
    assert info["out_of_range"][0, 0] and info["r_range"][0, 0] == -10.0
    assert info["lon"][0, 0] == pytest.approx(114.8) and info["distance_km"][0, 0] == 0.0
    region = {"lon": [112.0, 112.7]}
    *_, info = one_step(field, [[112.5, 18.0, 5]], [STRAIGHT_ON], fleet=EAST, region=region)
    assert info["out_of_range"][0, 0]


def test_seabed_and_land_block_the_move():
    mask = np.ones((N_LAYER, 20, 30), bool)
    mask[6:, :, 8:] = False  # seabed under the eastern part below layer 6
    mask[:, 15:, 20] = False  # a one-cell-wide island wall
    field = make_field(mask=mask)
    *_, info = one_step(field, [[112.5, 18.0, 8]], [STRAIGHT_ON], fleet=EAST)
    assert info["collided"][0, 0] and info["r_obst"][0, 0] == -10.0 and info["lon"][0, 0] == pytest.approx(112.5)
    *_, info = one_step(field, [[113.8, 18.7, 3]], [STRAIGHT_ON], fleet=EAST)  # crosses the wall at 114.0
    assert info["collided"][0, 0]


OBSTACLES = [
    {"spheres": [{"centre": [112.75, 18.0, 5], "radius_km": 5.0}]},
    {"cuboids": [{"lon": [112.7, 112.8], "lat": [17.9, 18.1], "layers": [4, 6]}]},
    {"cuboids": [{"lon": [112.70, 112.701], "lat": [17.9, 18.1], "layers": [1, 10]}]},  # thin: between start and end
    {"dynamic": [{"lon": [113.1, 113.2], "lat": [17.9, 18.1], "layers": [1, 10], "velocity_kmh": [-6.0, 0.0]}]},  # crosses mid-move
]


@pytest.mark.parametrize("obstacles", OBSTACLES, ids=["sphere", "cuboid", "thin-cuboid", "dynamic"])
def test_each_obstacle_type_blocks_the_move(field, obstacles):
    *_, info = one_step(field, [[112.5, 18.0, 5]], [STRAIGHT_ON], fleet=EAST, obstacles=obstacles)
    assert info["collided"][0, 0] and info["lon"][0, 0] == pytest.approx(112.5)
    *_, clear = one_step(field, [[112.5, 18.6, 5]], [STRAIGHT_ON], fleet=EAST, obstacles=obstacles)
    assert not clear["collided"][0, 0]


def test_dynamic_obstacle_moves_uniformly(field):
    obstacles = {"dynamic": [{"lon": [113.0, 113.1], "lat": [18.0, 18.1], "layers": [1, 10], "velocity_kmh": [3.0, -1.0]}]}
    env = FleetEnv(field, scenario([[112.5, 17.5, 5]], obstacles=obstacles))
    lo0, hi0 = env.obstacles.dynamic_bounds(0.0)
    lo, hi = env.obstacles.dynamic_bounds(12.0)
    dx_cells = 36.0 / (0.1 * KM_PER_DEG * np.cos(np.deg2rad(18.05)))
    np.testing.assert_allclose((lo - lo0)[0], [dx_cells, -12.0 / (0.1 * KM_PER_DEG), 0.0])
    np.testing.assert_allclose(hi - lo, hi0 - lo0)
    centre_12h = 0.5 * (lo + hi)[0]
    assert env.obstacles.occupied(centre_12h, 12.0) and not env.obstacles.occupied(centre_12h, 0.0)


def test_local_patch_sees_obstacles_and_field():
    mask = np.ones((N_LAYER, 20, 30), bool)
    mask[:, :, 11:] = False  # land east of x = 10
    env = FleetEnv(make_field(grad_score=1.5, mask=mask), scenario([[113.0, 18.0, 1]]))
    obs, _ = env.reset()
    patch = obs["local"][0, 0]  # (channel, layer, lat, lon)
    assert patch.shape == (3, 5, 5, 5)
    assert (patch[2, :2] == 1).all()  # above the surface: outside the grid
    assert (patch[2, 2:, :, 3:] == 1).all() and (patch[2, 2:, :, :3] == 0).all()  # land from x = 11
    assert (patch[1, 2:, :, :3] == 1.5).all()  # the coming step's gradient
    assert obs["self"].shape == (1, 1, 7) and obs["frame"].tolist() == [0]
    assert env.global_frames.shape == (21, 3, N_LAYER, 20, 30)


def test_episode_has_twenty_moves(field):
    env = FleetEnv(field, scenario([[112.5, 18.0, 5]]))
    env.reset()
    ends = [env.step(np.array([[STRAIGHT_ON]]))[2:4] for _ in range(20)]
    assert [bool(terminated[0]) for terminated, _ in ends] == [False] * 19 + [True]
    assert not any(truncated.any() for _, truncated in ends)  # the mission's end is terminal, not a time limit
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.array([[STRAIGHT_ON]]))
    assert env.reset()[0]["frame"][0] == 0


def test_vectorised_envs_equal_separate_envs(field):
    rng = np.random.default_rng(0)
    starts = [[112.5, 18.0, 5], [113.2, 17.6, 3], [113.0, 18.5, 7]]
    obstacles = OBSTACLES[0] | OBSTACLES[3]
    actions = rng.integers(0, 81, (20, 4, 3))
    many = FleetEnv(make_field(u=0.2, v=0.1), scenario(starts, currents=True, obstacles=obstacles), n_envs=4)
    many.reset()
    together = [many.step(a)[1] for a in actions]
    for e in range(4):
        one = FleetEnv(make_field(u=0.2, v=0.1), scenario(starts, currents=True, obstacles=obstacles))
        one.reset()
        alone = [one.step(a[e : e + 1])[1] for a in actions]
        np.testing.assert_allclose(np.array(together)[:, e], np.array(alone)[:, 0])


def test_same_seed_same_starts(field):
    jittered = scenario([[113.0, 18.0, 5]] * 2, start_jitter_km=10.0)
    first = FleetEnv(field, jittered, n_envs=3, seed=7).reset()[0]["self"]
    again = FleetEnv(field, jittered, n_envs=3, seed=7).reset()[0]["self"]
    other = FleetEnv(field, jittered, n_envs=3, seed=8).reset()[0]["self"]
    np.testing.assert_array_equal(first, again)
    assert not np.allclose(first, other)


@pytest.mark.parametrize(
    "start, message",
    [([111.0, 18.0, 5], r"\[111.0, 18.0, 5.0\]: longitude 111 outside the region's 112 … "),
     ([113.0, 18.0, 12], rf"layer 12 of {N_LAYER}: outside the region's layers 1 … {N_LAYER} \(a field of fewer layers"),
     ([113.0, 18.0, 9], "below the seabed")],
)
def test_bad_starts(start, message):
    mask = np.ones((N_LAYER, 20, 30), bool)
    mask[7:] = False
    with pytest.raises(ConfigError, match=rf"test.yaml: fleet.starts\[0\].*{message}"):
        FleetEnv(make_field(mask=mask), scenario([start]))


def test_start_inside_an_obstacle(field):
    with pytest.raises(ConfigError, match="inside an obstacle"):
        FleetEnv(field, scenario([[112.75, 18.0, 5]], obstacles=OBSTACLES[0]))


def test_currents_needed_but_missing():
    with pytest.raises(ConfigError, match="needs currents"):
        FleetEnv(make_field(u=None), scenario([[113.0, 18.0, 5]], currents=True))


def test_scenario_step_must_match_the_field_frames(field):
    with pytest.raises(ConfigError, match="step_hours: 3.0 h, but the field's frames are 6 h apart"):
        FleetEnv(field, scenario([[113.0, 18.0, 5]], step_hours=3.0))


def test_action_mask_marks_moves_that_leave_the_region_or_hit_obstacles():
    env = FleetEnv(make_field(), scenario([[113.4, 18.0, 5]]), n_envs=2)
    env.reset()
    mask = env.action_mask()
    assert mask.shape == (2, 1, 81) and mask.dtype == bool and mask.any()
    actions = np.broadcast_to(np.arange(81), (2, 1, 81))
    move = env.transition(env.pos[:, :, None, :], env.heading[..., None], actions, env.t)
    np.testing.assert_array_equal(mask, ~(move["collided"] | move["out_of_range"]))
    env.pos[:] = [14, env.grid.shape[1] - 1, 4]  # on the north edge, heading north: moves ahead leave the region
    edge = env.action_mask()
    assert not edge.all() and edge.any()


@pytest.mark.parametrize("current_factor", [True, False])
def test_a_planners_preview_is_the_steps_reward_for_every_action(current_factor):
    """candidate_rewards and step compose Eq. 9 from the same table: with one AUV the preview is exact,
    for every action, blocked ones included (currents on, an obstacle, the region's edge near)."""
    obstacles = {"spheres": [{"centre": [112.35, 17.5, 3], "radius_km": 8.0}]}
    env = FleetEnv(varied_field(u=0.3), scenario([[112.2, 17.5, 3]], currents=True, rewards={"current_factor": current_factor, "k_collab": 0.05},
                                                    obstacles=obstacles))
    env.reset()
    preview = env.candidate_rewards()[0, 0]
    for action in range(81):
        env.reset()
        _, reward, *_ = env.step(np.array([[action]]))
        assert reward[0, 0] == preview[action], action


def test_without_the_current_factor_currents_still_carry_the_auv():
    mission = {"currents": True, "fleet": {"heading_deg": 30.0}}
    paid, plain = (FleetEnv(make_field(u=0.3), scenario([[112.5, 17.5, 3]], rewards={"current_factor": f}, **mission)) for f in (True, False))
    for env in (paid, plain):
        env.reset()
    action = np.array([[action_index(0, 0)]])
    (_, r_paid, *_, info_paid), (_, r_plain, *_, info_plain) = paid.step(action), plain.step(action)
    np.testing.assert_array_equal(paid.pos, plain.pos)  # same drift
    assert info_plain["r_cur"][0, 0] == info_paid["r_cur"][0, 0] != 0  # recorded ...
    assert r_plain[0, 0] == pytest.approx(info_plain["r_grad"][0, 0] + info_plain["r_collab"][0, 0])  # ... but not paid
    assert r_paid[0, 0] == pytest.approx((1 + info_paid["r_cur"][0, 0]) * info_paid["r_grad"][0, 0] + info_paid["r_collab"][0, 0])
