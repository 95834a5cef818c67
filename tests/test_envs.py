"""The Gymnasium environments (quadpilot.envs): the API's contract, the physics they fly, and
a vector environment equal to single ones."""

from __future__ import annotations

import math
import runpy
import subprocess
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

import quadpilot as qp  # noqa: E402
import quadpilot.envs  # noqa: E402
from quadpilot.core import envstep  # noqa: E402
from quadpilot.core import params as P  # noqa: E402
from quadpilot.envs import HoverEnv, HoverVectorEnv  # noqa: E402
from quadpilot.scenario import Hurdle  # noqa: E402

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


@pytest.mark.parametrize(("attitude", "action"), [
    ("rotation", "rotor_speeds"), ("quaternion", "rotor_speeds"), ("rotation", "thrust_rates"),
    ("quaternion", "attitude")])
def test_hover_passes_gymnasiums_env_checker(attitude: str, action: str) -> None:
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make("quadpilot/Hover-v0", attitude=attitude, action=action)
    with warnings.catch_warnings():
        # the observation's bounds are infinite on purpose (a state the vehicle can reach)
        warnings.filterwarnings("ignore", message=".*Box observation space m.*infinity")
        check_env(env.unwrapped, skip_render_check=True)
    assert env.observation_space.shape == ((22,) if attitude == "rotation" else (17,))


def test_the_observation_is_the_vehicles_state_in_the_documented_layout() -> None:
    env = HoverEnv(target=(1.0, 2.0, 10.0), start_spread=0.0, start_yaw=0.0)
    observation, _ = env.reset(seed=0)  # at the target, level, at rest
    assert np.allclose(observation[0:6], 0.0)
    assert np.allclose(observation[6:15].reshape(3, 3), np.eye(3))  # body FRD → NED
    assert np.allclose(observation[15:], 0.0)
    # rotors at the hover speed of the start: the action 0 holds it
    for _ in range(50):
        observation, *_ = env.step(np.zeros(4))
    assert abs(observation[2]) < 0.01 and np.linalg.norm(observation[3:6]) < 0.02
    # all four slower: it sinks below the target (error up, velocity down), the action shown
    for _ in range(30):
        observation, *_ = env.step(np.full(4, -0.2))
    assert observation[2] > 0.05 and observation[5] < -0.1
    assert np.allclose(observation[18:22], -0.2)
    # the front rotor faster and the back slower: nose up, pitching about +y body
    env.reset(seed=0)
    observation, *_ = env.step(np.array([0.3, 0.0, -0.3, 0.0]))
    assert observation[16] > 0.0 and abs(observation[15]) < 1e-3 * observation[16]


def test_falling_with_the_rotors_slowed_is_free_fall_until_the_ground_terminates_it() -> None:
    env = HoverEnv(start_spread=0.0, vehicle="luukkonen2011", target=(0.0, 0.0, 2.0))
    env.reset(seed=0)
    # the rotors at their least (0 rad/s for this vehicle) after their lag: close to free fall
    steps = 0
    terminated = truncated = False
    while not (terminated or truncated):
        _, reward, terminated, truncated, info = env.step(-np.ones(4))
        steps += 1
    assert terminated and not truncated and reward == -100.0
    assert info["ending"] == "crashed" and info["status"] == 3  # at about 6 m/s
    # from 2 m with nothing but the motors' lag holding it up: at least the free-fall time
    assert steps * env.control_period >= math.sqrt(2 * 2.0 / 9.80665) - 0.011
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(4))


def test_an_unbalanced_action_flips_the_vehicle_and_the_tilt_limit_terminates() -> None:
    env = HoverEnv(start_spread=0.0, max_tilt=0.5)
    env.reset(seed=0)
    steps = 0
    terminated = False
    while not terminated and steps < 200:
        observation, _, terminated, _, info = env.step(np.array([0.0, 1.0, 0.0, -1.0]))
        steps += 1
    assert terminated and steps < 100 and info["ending"] == "tilt"
    tilt = math.acos(observation[14])  # the body's z axis against the vertical (NED r22)
    assert tilt > 0.5


def test_the_rate_action_is_flown_by_the_inner_loops_rate_terms() -> None:
    env = HoverEnv(action="thrust_rates", start_spread=0.0, start_yaw=0.0, max_rate=3.0)
    observation, _ = env.reset(seed=0)
    for _ in range(100):  # thrust at the weight, no rates: it holds
        observation, *_ = env.step(np.zeros(4))
    assert np.linalg.norm(observation[0:3]) < 0.02 and np.linalg.norm(observation[15:18]) < 1e-6
    for _ in range(20):  # a roll rate of 0.1 × 3 rad/s, reached within 0.2 s
        observation, *_ = env.step(np.array([0.0, 0.1, 0.0, 0.0]))
    assert observation[15] == pytest.approx(0.3, rel=0.05)
    assert abs(observation[16]) < 0.01 and abs(observation[17]) < 0.01


@pytest.mark.parametrize("law", ["paper", "geometric", "pid", "robust"])
def test_the_attitude_action_is_flown_by_the_chosen_controllers_inner_loop(law: str) -> None:
    env = HoverEnv(action="attitude", start_spread=0.0, start_yaw=0.0, max_angle=0.5,
                   controller=qp.Controller.preset(law), max_tilt=1.0)
    env.reset(seed=0)
    for _ in range(150):  # roll 0.1 rad, pitch −0.05 rad, yaw 0.3 rad, the weight's thrust
        observation, _, terminated, _, _ = env.step(np.array([0.2, -0.1, 0.3 / math.pi, 0.0]))
        assert not terminated
    rotation = observation[6:15].reshape(3, 3)  # body FRD → NED
    roll = math.atan2(rotation[2, 1], rotation[2, 2])
    pitch = -math.asin(rotation[2, 0])
    yaw = math.atan2(rotation[1, 0], rotation[0, 0])
    assert (roll, pitch, yaw) == pytest.approx((0.1, -0.05, 0.3), abs=0.01)


def test_the_rotation_matrix_is_a_rotation_and_agrees_with_the_quaternion() -> None:
    matrix, quaternion = HoverEnv(), HoverEnv(attitude="quaternion")
    for env in (matrix, quaternion):
        env.reset(seed=4)
    actions = np.random.default_rng(2).uniform(-0.3, 0.3, (30, 4))
    for action in actions:
        rows = matrix.step(action)[0][6:15].reshape(3, 3)
        w, x, y, z = quaternion.step(action)[0][6:10]
        expected = np.array([
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
        assert np.allclose(rows, expected, atol=1e-12)
        assert np.linalg.det(rows) == pytest.approx(1.0)


def test_ending_an_episode_early_never_pays() -> None:
    # far from the target every step's reward is negative; a crash costs more than all of them
    env = HoverEnv(start_spread=4.0)
    env.reset(seed=0)
    flipped = 0.0
    terminated = False
    while not terminated:
        _, reward, terminated, _, _ = env.step(np.array([0.0, 1.0, 0.0, -1.0]))
        flipped += reward
    assert reward == -100.0
    env.reset(seed=0)
    held = 0.0
    for _ in range(1000):
        _, reward, terminated, truncated, _ = env.step(np.zeros(4))
        held += reward
        if terminated or truncated:
            break
    assert flipped < -100.0 and held > -1000.0 * 2.1  # at most 4√3 m off: −2.5 a step, no more


def test_an_episode_is_truncated_at_its_time_limit() -> None:
    env = HoverEnv(episode_time=0.5, start_spread=0.0)
    env.reset(seed=0)
    ends = [env.step(np.zeros(4))[3:] for _ in range(50)]
    assert [truncated for truncated, _ in ends] == [False] * 49 + [True]
    assert [info["ending"] for _, info in ends] == ["flying"] * 49 + ["time_limit"]


def test_the_same_seed_gives_the_same_episode() -> None:
    def episode(seed: int) -> np.ndarray:
        env = HoverEnv()
        observations = [env.reset(seed=seed)[0]]
        actions = np.random.default_rng(1).uniform(-0.1, 0.1, (100, 4))
        observations += [env.step(action)[0] for action in actions]
        return np.array(observations)

    assert np.array_equal(episode(3), episode(3))
    assert not np.array_equal(episode(3), episode(4))


def assert_vector_equals_single(name: str, options: dict[str, Any], count: int, steps: int,
                                scale: float) -> int:
    """That ``count`` environments of ``name`` in its vector env equal single ones stepped with
    the same seeds and random actions (of at most ``scale``), observation for observation, bit
    for bit, across episode ends; returns the episodes that ended."""
    vector = gymnasium.make_vec(name, num_envs=count, vectorization_mode="vector_entry_point",
                                **options)
    assert isinstance(vector.unwrapped, quadpilot.envs.QuadpilotVectorEnv)
    actions = np.random.default_rng(7).uniform(-scale, scale, (steps, count, 4))
    observations, _ = vector.reset(seed=10)
    got: list[tuple[Any, ...]] = [(observations,)]
    for batch in actions:
        observation, reward, terminated, truncated, infos = vector.step(batch)
        got.append((observation, reward, terminated, truncated, infos["status"],
                    infos["ending"]))

    ended = 0
    for i in range(count):
        env = gymnasium.make(name, **options).unwrapped
        observation, _ = env.reset(seed=10 + i)
        assert np.array_equal(got[0][0][i], observation)
        done = False
        for k, batch in enumerate(actions, start=1):
            vector_observation, vector_reward, vector_terminated, vector_truncated, *why = (
                part[i] for part in got[k])
            if done:  # the vector env resets on the step after the end, ignoring the action
                observation, _ = env.reset()
                assert vector_reward == 0.0 and not vector_terminated and not vector_truncated
                done = False
            else:
                observation, reward, terminated, truncated, info = env.step(batch[i])
                assert (vector_reward, vector_terminated, vector_truncated, *why) == (
                    reward, terminated, truncated, info["status"], info["ending"])
                done = terminated or truncated
                ended += done
            assert np.array_equal(vector_observation, observation)
    return ended


@pytest.mark.parametrize("action", ["rotor_speeds", "thrust_rates", "attitude"])
def test_the_vector_env_equals_single_envs_with_the_same_seeds_and_actions(action: str) -> None:
    count = 6
    options: dict[str, Any] = dict(
        action=action, controller=qp.Controller.preset("pid") if action == "attitude" else None,
        episode_time=0.4, max_tilt=0.6, randomize={"mass": 0.2, "wind_speed": 3.0},
        environment=qp.Environment(wind=qp.Wind(turbulence="moderate")))
    ended = assert_vector_equals_single("quadpilot/Hover-v0", options, count, 120, 0.6)
    assert ended >= count  # every env ended at least one episode (truncated at 0.4 s at least)


def test_the_scripted_pd_example_solves_hover() -> None:
    example = runpy.run_path(str(EXAMPLES / "hover_pd.py"))
    for seed in range(3):
        total, distance, terminated = example["fly"](seed)
        assert not terminated
        assert distance < 0.05  # m, after 10 s from up to 1.7 m away
        assert total > 0.8 * 1000  # most of the alive reward of 1000 steps


def test_each_episode_draws_its_vehicle_and_wind_from_the_seed() -> None:
    env = HoverEnv(randomize={"mass": 0.2, "inertia": 0.1, "motor_time_constant": 0.5,
                              "wind_speed": 4.0})
    nominal = env.vehicle

    def drawn(seed: int | None) -> np.ndarray:
        env.reset(seed=seed)
        return np.array(env._world.params[0], dtype=np.float64)

    first, again, other = drawn(5), drawn(5), drawn(6)
    assert np.array_equal(first, again) and not np.array_equal(first, other)
    masses = np.array([drawn(None)[P.MASS] for _ in range(200)]) / nominal.mass
    assert 0.8 <= masses.min() < 0.85 and 1.15 < masses.max() <= 1.2
    inertia = np.array([drawn(None)[P.IXX : P.IZZ + 1] for _ in range(50)]) / nominal.inertia
    assert inertia.min() >= 0.9 and inertia.max() <= 1.1
    assert np.std(inertia[:, 0] - inertia[:, 1]) > 0.01  # each axis drawn on its own
    winds = np.array([np.hypot(*drawn(None)[[P.WIND_NORTH, P.WIND_EAST]]) for _ in range(200)])
    assert winds.max() <= 4.0 and winds.min() < 0.5 and winds.max() > 3.5


def test_a_drawn_wind_carries_the_hovering_vehicle_downwind() -> None:
    # the default vehicle has rotor drag: at the hover action the air drags it along
    env = HoverEnv(randomize={"wind_speed": 5.0}, start_spread=0.0, start_yaw=0.0)
    for seed in range(3):
        env.reset(seed=seed)
        wind = env._world.params[0][[P.WIND_NORTH, P.WIND_EAST]]
        for _ in range(100):
            observation, *_ = env.step(np.zeros(4))
        velocity = observation[3:5]
        cosine = velocity @ wind / (np.linalg.norm(velocity) * np.linalg.norm(wind))
        assert cosine > 0.95 and np.linalg.norm(velocity) > 0.2


def test_turbulence_is_drawn_anew_each_episode_unless_the_wind_sets_its_seed() -> None:
    def flown(wind: qp.Wind, seed: int) -> np.ndarray:
        env = HoverEnv(environment=qp.Environment(wind=wind), start_spread=0.0, start_yaw=0.0)
        env.reset(seed=seed)
        return np.array([env.step(np.zeros(4))[0] for _ in range(100)])

    gusty = qp.Wind(turbulence="severe")
    assert np.array_equal(flown(gusty, 1), flown(gusty, 1))
    assert not np.array_equal(flown(gusty, 1), flown(gusty, 2))
    fixed = qp.Wind(turbulence="severe", seed=9)
    assert np.array_equal(flown(fixed, 1), flown(fixed, 2))


def test_make_vecs_episode_limit_truncates_like_a_time_limit() -> None:
    envs = gymnasium.make_vec("quadpilot/Hover-v0", num_envs=2, max_episode_steps=5,
                              vectorization_mode="vector_entry_point", start_spread=0.0)
    envs.reset(seed=0)
    truncations = [bool(envs.step(np.zeros((2, 4)))[3].all()) for _ in range(5)]
    assert truncations == [False] * 4 + [True]


def test_the_vector_env_refuses_misuse_in_one_line_and_honours_a_reset_mask() -> None:
    envs = HoverVectorEnv(num_envs=np.int64(3))
    with pytest.raises(RuntimeError, match="reset"):
        envs.step(np.zeros((3, 4)))
    envs.reset(seed=0)
    for shape in [(4,), (3, 3), (4, 3), (12,)]:
        with pytest.raises(ValueError, match=r"must have shape \(3, 4\)"):
            envs.step(np.zeros(shape))
    for _ in range(20):
        observations, _, _, _, infos = envs.step(np.full((3, 4), -0.2))
    assert np.allclose(infos["time_s"], 0.2) and infos["_time_s"].all()
    reset, infos = envs.reset(options={"reset_mask": [True, False, True]})
    assert np.array_equal(reset[1], observations[1])  # env 1 kept its state, sinking
    assert not np.array_equal(reset[0], observations[0])
    assert list(infos["time_s"]) == [0.0, pytest.approx(0.2), 0.0]
    with pytest.raises(ValueError, match="seed must be"):
        envs.reset(seed="x")  # type: ignore[arg-type]
    single = HoverEnv()
    single.reset(seed=0)
    with pytest.raises(ValueError, match=r"must have shape \(4,\)"):
        single.step(np.zeros((2, 2)))
    # a NaN in the action is taken as 0 (the observation shows it so)
    observation = single.step(np.array([np.nan, 0.0, 0.0, 0.0]))[0]
    assert np.all(np.isfinite(observation)) and observation[18] == 0.0


def test_bad_options_are_refused() -> None:
    with pytest.raises(ValueError, match="action"):
        HoverEnv(action="wings")
    with pytest.raises(ValueError, match="reward has no term 'speed'"):
        HoverEnv(reward={"speed": 1.0})
    with pytest.raises(ValueError, match="whole number of physics steps"):
        HoverEnv(control_rate=300.0)
    with pytest.raises(ValueError, match="randomize has no field 'colour'"):
        HoverEnv(randomize={"colour": 0.1})
    with pytest.raises(ValueError, match=r"randomize\['mass'\] must be from 0 to below 1"):
        HoverEnv(randomize={"mass": 1.5})
    with pytest.raises(ValueError, match="num_envs"):
        HoverVectorEnv(num_envs=0)
    with pytest.raises(ValueError, match="Hover-v0 has no option 'speed'"):
        HoverEnv(speed=3.0)
    with pytest.raises(ValueError, match="target must be three finite numbers"):
        HoverEnv(target=(1.0, 2.0))
    with pytest.raises(ValueError, match="must exceed start_spread"):
        HoverEnv(target=(0.0, 0.0, 0.5))
    with pytest.raises(ValueError, match="must be a finite number"):
        HoverEnv(reward={"alive": float("nan")})
    with pytest.raises(ValueError, match="inside the arena"):
        HoverEnv(start_spread=6.0, target=(0.0, 0.0, 20.0))
    with pytest.raises(ValueError, match="max_episode_steps"):
        HoverVectorEnv(num_envs=2, max_episode_steps=2.5)  # type: ignore[arg-type]


def test_importing_quadpilot_does_not_import_gymnasium() -> None:
    code = "import sys, quadpilot; quadpilot.Vehicle; print('gymnasium' in sys.modules)"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            check=True)
    assert result.stdout.strip() == "False"
    assert "quadpilot/Hover-v0" in gymnasium.registry
    assert quadpilot.envs.HoverEnv is HoverEnv


# ---------------------------------------------------------------- Waypoints-v0 and Hurdles-v0

def _pd_policy(env: Any) -> Any:
    return runpy.run_path(str(EXAMPLES / "hover_pd.py"))["pd_policy"](env)


@pytest.mark.parametrize(("name", "options"), [
    ("quadpilot/Waypoints-v0", {}), ("quadpilot/Waypoints-v0", {"attitude": "quaternion"}),
    ("quadpilot/Hurdles-v0", {}), ("quadpilot/Hurdles-v0", {"action": "thrust_rates"}),
    ("quadpilot/Hover-v0", {"sensors": "typical"})])
def test_every_env_passes_gymnasiums_env_checker(name: str, options: dict[str, Any]) -> None:
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make(name, **options)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*Box observation space m.*infinity")
        check_env(env.unwrapped, skip_render_check=True)
    base = 22 if options.get("attitude") != "quaternion" else 17
    extra = {"quadpilot/Waypoints-v0": 2 * 3, "quadpilot/Hurdles-v0": 16,
             "quadpilot/Hover-v0": 0}[name]
    assert env.observation_space.shape == (base + extra,)


def test_the_vector_waypoints_and_hurdles_envs_equal_single_ones() -> None:
    options: dict[str, Any] = dict(episode_time=1.0, randomize={"mass": 0.1},
                                   sensors=qp.Sensors(preset="typical"))
    assert assert_vector_equals_single("quadpilot/Waypoints-v0", options, 4, 150, 0.3) >= 4
    # hurdles drawn anew every episode, near the vehicle
    options = dict(episode_time=1.5, radius=2.0, start=(0.0, 0.0, 5.0), goal=(4.0, 0.0, 5.0),
                   hurdle_count=6, between=(0.0, 1.0), hurdle_spread=2.5, keep_clear=1.3)
    assert assert_vector_equals_single("quadpilot/Hurdles-v0", options, 4, 300, 0.5) >= 4


def test_the_waypoints_are_visited_in_order_and_the_last_ends_the_episode_a_success() -> None:
    waypoints = [(3.0, 0.0, 10.0), (3.0, 3.0, 11.0), (0.0, 3.0, 10.0)]
    env = gymnasium.make("quadpilot/Waypoints-v0", waypoints=waypoints, start_spread=0.0,
                         start_yaw=0.0).unwrapped
    policy = _pd_policy(env)
    observation, info = env.reset(seed=0)
    assert np.array_equal(env.targets, waypoints) and info["targets_reached"] == 0
    reached, rewards = [], []
    terminated = truncated = False
    while not (terminated or truncated):
        current = info["targets_reached"]
        # the next targets follow the current one, relative to the vehicle (the last repeated)
        for ahead in (1, 2):
            later = waypoints[min(current + ahead, 2)]
            shown = observation[19 + 3 * ahead:22 + 3 * ahead] - observation[0:3]
            assert np.allclose(shown, np.subtract(later, waypoints[current]), atol=1e-9)
        observation, reward, terminated, truncated, info = env.step(policy(observation))
        rewards.append(reward)
        if info["targets_reached"] > current:
            reached.append(current)
    assert terminated and not truncated and info["is_success"] and info["status"] == 0
    assert info["ending"] == "success" and reached == [0, 1, 2]
    # the last step paid the waypoint bonus, not the termination's penalty
    assert rewards[-1] > 9.0
    # the return: 10 per metre of the route flown (3 + √10 + √10 m from the start, less the
    # final distance to the last waypoint, wherever the waypoints were entered), 10 per
    # waypoint, less the small rate and action terms (0.01 each per rad/s and per unit²)
    final = float(np.linalg.norm(observation[0:3]))
    progress = 3.0 + 2.0 * math.sqrt(10.0) - final
    assert 10.0 * progress + 30.0 - 3.0 < sum(rewards) < 10.0 * progress + 30.0
    # the final step's observation still points at the last waypoint, within the radius
    assert np.linalg.norm(observation[0:3]) <= 0.5 + 0.05


def test_a_waypoint_passed_between_two_control_steps_is_reached() -> None:
    # falling from rest past a waypoint 1 m down at about 4.4 m/s: 4.4 cm a physics step and
    # 44 cm a control step, through a sphere 6 cm across
    env = gymnasium.make("quadpilot/Waypoints-v0", waypoints=[(0.0, 0.0, 9.0), (0.0, 0.0, 2.0)],
                         radius=0.03, start_spread=0.0, start_yaw=0.0).unwrapped
    env.reset(seed=0)
    distances, reached = [], 0
    while not reached:
        observation, _, terminated, _, info = env.step(-np.ones(4))
        reached = info["targets_reached"]
        if not reached:
            distances.append(float(np.linalg.norm(observation[0:3])))
        assert not terminated
    assert min(distances) > 0.03  # never within it at a control step


def test_straying_from_the_target_ends_the_episode_beyond_the_arena() -> None:
    env = HoverEnv(start_spread=0.0, arena=2.0, target=(0.0, 0.0, 10.0))
    env.reset(seed=0)
    terminated = False
    while not terminated:  # rotors faster: it climbs away from the target
        observation, reward, terminated, _, info = env.step(np.full(4, 0.3))
    assert info["ending"] == "arena" and reward == -100.0 and observation[2] < -2.0


def test_the_observation_slices_name_its_parts() -> None:
    for name, options, size in (("Hover-v0", {}, 22), ("Waypoints-v0", {"lookahead": 3}, 31),
                                ("Hurdles-v0", {"attitude": "quaternion"}, 33)):
        env = gymnasium.make(f"quadpilot/{name}", **options).unwrapped
        slices = env.observation_slices
        observation, _ = env.reset(seed=0)
        assert sum(part.stop - part.start for part in slices.values()) == size
        assert slices["ranges"].stop - slices["ranges"].start == (
            16 if name == "Hurdles-v0" else 0)
        assert np.array_equal(observation[slices["error"]], observation[0:3])
        assert np.all(observation[slices["action"]] == 0.0)
        if name == "Waypoints-v0":
            later = observation[slices["targets"]].reshape(3, 3) - observation[0:3]
            assert np.allclose(later, env.targets[1:4] - env.targets[0])


def test_the_reactive_example_reaches_the_goal_past_drawn_hurdles(
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.syspath_prepend(str(EXAMPLES))  # it imports hover_pd beside it
    example = runpy.run_path(str(EXAMPLES / "hurdles_reactive.py"))
    for seed in range(4):
        _, success, ending = example["fly"](seed)
        assert success and ending == "success"


def test_drawn_waypoints_keep_their_spacing_and_climb_and_follow_the_seed() -> None:
    env = gymnasium.make("quadpilot/Waypoints-v0", waypoint_count=6, spacing=(2.0, 4.0),
                         climb=1.0).unwrapped
    routes = []
    for seed in (1, 2, 1):
        env.reset(seed=seed)
        route = np.vstack([[0.0, 0.0, 10.0], env.targets])
        gaps = np.linalg.norm(np.diff(route, axis=0), axis=1)
        assert np.all((gaps >= 2.0 - 1e-9) & (gaps <= 4.0 + 1e-9))
        assert np.all(np.abs(np.diff(route[:, 2])) <= 1.0 + 1e-9)
        routes.append(route)
    assert np.array_equal(routes[0], routes[2]) and not np.array_equal(routes[0], routes[1])


def _ray_reference(x: float, y: float, angle: float, reach: float, hurdles: list[Any],
                   altitude: float) -> float:
    """The distance along a horizontal ray to the nearest hurdle it meets, by shapely."""
    import shapely

    origin = shapely.Point(x, y)
    ray = shapely.LineString([(x, y), (x + reach * math.cos(angle),
                                       y + reach * math.sin(angle))])
    best = reach
    for hurdle in hurdles:
        if hurdle.height is not None and altitude >= hurdle.height:
            continue
        met = ray.intersection(hurdle.polygon().exterior)
        if not met.is_empty:
            best = min(best, origin.distance(met))
    return best


def test_the_range_sensor_reads_the_distance_to_the_hurdles_as_shapely_does() -> None:
    hurdles = [Hurdle(vertices=[(3.0, -1.0), (4.0, -1.0), (4.0, 1.0), (3.0, 1.0)]),  # north
               # concave: an L to the south, seen into its notch
               Hurdle(vertices=[(-6.0, -3.0), (-3.0, -3.0), (-3.0, -2.0), (-5.0, -2.0),
                                   (-5.0, 3.0), (-6.0, 3.0)]),
               Hurdle(vertices=[(-1.0, -5.0), (1.0, -5.0), (1.0, -4.0), (-1.0, -4.0)],
                         height=3.0),  # west, below the vehicle: not seen
               Hurdle(vertices=[(2.0, 3.0), (3.0, 4.0), (2.0, 5.0)], height=8.0)]  # north-east
    env = gymnasium.make("quadpilot/Hurdles-v0", hurdles=hurdles, start=(0.0, 0.0, 5.0),
                         goal=(0.0, 0.0, 5.0), start_spread=1.0, start_yaw=math.pi,
                         range_beams=24, range_max=7.0).unwrapped
    unseen_west = 0
    for seed in range(12):
        observation, _ = env.reset(seed=seed)
        state = env._world.states[0]
        rotation = observation[6:15].reshape(3, 3)
        heading = math.atan2(rotation[1, 0], rotation[0, 0])
        x, y, altitude = state[0], state[1], -state[2]
        readings = observation[22:]
        for k, reading in enumerate(readings):
            # headings clockwise from north: x north, y east, as the kernel's frames are
            reference = _ray_reference(x, y, heading + 2.0 * math.pi * k / 24, 7.0, hurdles,
                                       altitude)
            assert reading == pytest.approx(reference, abs=1e-9)
        west = round((-math.pi / 2 - heading) / (2 * math.pi / 24)) % 24
        unseen_west += readings[west] == 7.0  # the low hurdle 4 m west is not seen
    assert unseen_west == 12
    # a beam aimed at a corner meets the hurdle there or nearer, never beyond: rounding must
    # not let it slip between the corner's two sides (it did in 8 % of such beams)
    square = [(5.0 + math.cos(0.3 + a) * math.sqrt(2.0), 1.0 + math.sin(0.3 + a) * math.sqrt(2.0))
              for a in (math.pi * (2 * k + 1) / 4 for k in range(4))]
    rings = np.array([[*square, square[0]]], dtype=np.float64)
    boxes = np.array([[*rings[0].min(axis=0), *rings[0].max(axis=0)]])
    origins = np.random.default_rng(0).uniform(-5.0, 0.0, (500, 2))
    for origin in origins:
        for corner in square:
            gap = np.subtract(corner, origin)
            angle = math.atan2(gap[1], gap[0])
            reading = envstep.beam_range(origin[0], origin[1], math.cos(angle), math.sin(angle),
                                         1.0, 20.0, rings, np.array([5]), np.array([math.inf]),
                                         boxes)
            assert reading <= float(np.linalg.norm(gap)) + 1e-9
    # beam 0 looks straight ahead: north to the wall 3 m away
    env = gymnasium.make("quadpilot/Hurdles-v0", hurdles=hurdles[:1], start=(0.0, 0.0, 5.0),
                         goal=(0.0, 0.0, 5.0), start_spread=0.0, start_yaw=0.0).unwrapped
    observation, _ = env.reset(seed=0)
    assert observation[22] == pytest.approx(3.0) and observation[22 + 4] == 8.0  # east: none


def test_flying_into_a_hurdle_ends_the_episode_and_one_below_is_flown_over() -> None:
    wall = [(5.0, -3.0), (6.0, -3.0), (6.0, 3.0), (5.0, 3.0)]
    for height, crashed in ((None, True), (3.0, False)):
        env = gymnasium.make("quadpilot/Hurdles-v0", hurdles=[{"vertices": wall,
                                                               "height": height}],
                             start_spread=0.0, start_yaw=0.0).unwrapped
        policy = _pd_policy(env)
        observation, info = env.reset(seed=0)
        terminated = truncated = False
        while not (terminated or truncated):
            observation, reward, terminated, truncated, info = env.step(policy(observation))
        state = env._world.states[0]
        if crashed:  # the body touched the wall's face: the kernel's contact, not a guess
            assert terminated and info["status"] == 4 and reward == -100.0
            assert info["ending"] == "hurdle"
            assert 5.0 - env.vehicle.contact_radius <= state[0] < 5.0
            assert not info["is_success"]
        else:
            assert terminated and info["is_success"] and info["ending"] == "success"


def test_drawn_hurdles_keep_clear_of_the_start_and_the_goal() -> None:
    import shapely

    env = gymnasium.make("quadpilot/Hurdles-v0", hurdle_count=8, keep_clear=1.5).unwrapped
    world = env._world
    layouts = []
    for seed in range(20):
        env.reset(seed=seed)
        placed = 0
        for ring, size in zip(world.rings[0], world.sizes[0], strict=True):
            if size == 0:
                continue  # no room found in its tries: left out
            footprint = shapely.Polygon(ring[: size - 1])
            assert footprint.distance(shapely.Point(0.0, 0.0)) > 1.5
            assert footprint.distance(shapely.Point(12.0, 0.0)) > 1.5
            sides = np.linalg.norm(np.diff(ring[:3], axis=0), axis=1)
            assert np.all((sides >= 0.5 - 1e-9) & (sides <= 2.0 + 1e-9))
            placed += 1
        assert placed >= 4
        layouts.append(world.rings[0].copy())
    assert not np.array_equal(layouts[0], layouts[1])


def test_observing_through_ideal_sensors_and_the_ekf_sees_the_truth() -> None:
    # noiseless sensors: the EKF's estimate is the truth to rounding; the rewards (of the truth)
    # are the same bit for bit, the flight being open loop in the rotor speeds
    actions = np.random.default_rng(3).uniform(-0.1, 0.1, (200, 4))
    truth = HoverEnv()
    sensed = HoverEnv(sensors="ideal", estimator="ekf")
    observed = [truth.reset(seed=5)[0]], [sensed.reset(seed=5)[0]]
    for action in actions:
        for env, kept in zip((truth, sensed), observed, strict=True):
            observation, reward, *_ = env.step(action)
            kept.append(np.append(observation, reward))
    plain, estimated = (np.array(kept[1:]) for kept in observed)
    assert np.array_equal(plain[:, -1], estimated[:, -1])
    assert np.allclose(plain[:, :15], estimated[:, :15], atol=1e-6)  # position to attitude
    # the rates are the gyro's: its sample is the mean rate over its 1 ms, off the rate at its
    # end by about half a millisecond of the angular acceleration
    acceleration = np.abs(np.diff(plain[:, 15:18], axis=0)).max() / truth.control_period
    assert 0.0 < np.abs(plain[:, 15:18] - estimated[:, 15:18]).max() <= (
        2.0 * 0.5 * 0.001 * acceleration)
    assert np.array_equal(plain[:, 18:], estimated[:, 18:])


def test_noisy_sensors_put_their_noise_in_the_observation_not_in_the_reward() -> None:
    actions = np.random.default_rng(3).uniform(-0.05, 0.05, (300, 4))

    def episode(env: Any, seed: int) -> np.ndarray:
        rows = [np.append(env.reset(seed=seed)[0], 0.0)]
        rows += [np.append(*env.step(action)[:2]) for action in actions]
        return np.array(rows)

    plain = episode(HoverEnv(), 5)
    noisy = episode(HoverEnv(sensors="typical"), 5)
    assert np.array_equal(plain[:, -1], noisy[:, -1])  # the reward judges the truth
    # the position estimate is off by GPS-sized errors: centimetres to metres, not zero
    off = np.sqrt(np.mean((plain[1:, 0:3] - noisy[1:, 0:3]) ** 2))
    assert 0.02 < off < 3.0
    assert np.array_equal(noisy, episode(HoverEnv(sensors="typical"), 5))  # seeded
    assert not np.array_equal(noisy, episode(HoverEnv(sensors="typical"), 6))


def test_the_tasks_bad_options_are_refused_in_one_line() -> None:
    cases: list[tuple[str, dict[str, Any], str]] = [
        ("Waypoints-v0", {"waypoints": []}, "at least one waypoint"),
        ("Waypoints-v0", {"waypoints": [(1.0, 0.0, -2.0)]}, r"waypoints\[0\] must be three"),
        ("Waypoints-v0", {"waypoints": [(1.0, 0.0, 10.0), (30.0, 0.0, 10.0)]},
         r"waypoints\[1\] is 29 m from the one before"),
        ("Waypoints-v0", {"spacing": (5.0, 2.0)}, r"spacing must be \[low, high\]"),
        ("Waypoints-v0", {"lookahead": -1}, "lookahead"),
        ("Waypoints-v0", {"target": (0.0, 0.0, 1.0)}, "Waypoints-v0 has no option 'target'"),
        ("Hurdles-v0", {"hurdles": [{"vertices": [(-1, -1), (1, -1), (1, 1), (-1, 1)]}]},
         r"hurdles\[0\] comes within .* of the start"),
        ("Hurdles-v0", {"hurdles": [{"vertices": [(0, 5), (1, 6), (0, 6), (1, 5)]}]},
         r"hurdles\[0\]\.vertices: .*not simple"),
        ("Hurdles-v0", {"range_beams": -1}, "range_beams"),
        ("Hurdles-v0", {"between": (0.2, 1.5)}, "between"),
        ("Hurdles-v0", {"keep_clear": 0.1}, "keep_clear"),
        ("Waypoints-v0", {"spacing": 3.0}, r"spacing must be two numbers \[low, high\]"),
        ("Waypoints-v0", {"waypoints": [(1.0, 0.0, 10.0)], "waypoint_count": 3},
         "waypoint_count cannot be given with waypoints"),
        ("Waypoints-v0", {"waypoints": [(0.0, 0.0, 10.0), (9.8, 0.0, 10.0)]},
         "with the radius"),
        ("Waypoints-v0", {"waypoint_count": 2.5}, "waypoint_count must be a whole number"),
        ("Hurdles-v0", {"goal": (30.0, 0.0, 5.0)}, "arena .* of the goal: it is 30 m"),
        ("Hurdles-v0", {"hurdles": [], "hurdle_count": 2}, "hurdle_count cannot be given"),
        ("Hurdles-v0", {"hurdle_size": 1.0}, "hurdle_size must be two numbers"),
        ("Hover-v0", {"reward": {"alive": None}}, r"reward\['alive'\] must be a finite"),
        ("Hover-v0", {"randomize": {"mass": "x"}}, r"randomize\['mass'\] must be a finite"),
        ("Hover-v0", {"environment": "windy"}, "environment must be a quadpilot.Environment"),
        ("Hover-v0", {"controller": "bogus"}, "unknown controller preset 'bogus'"),
        ("Hover-v0", {"controller": 3}, "controller must be a preset's name"),
        ("Hover-v0", {"max_tilt": 4.0}, "max_tilt must be at most π"),
        ("Hover-v0", {"sensors": "perfect"}, "sensors"),
        ("Hover-v0", {"sensors": "typical", "dt": 0.02, "control_rate": 50.0}, "rate"),
    ]
    for name, options, message in cases:
        with pytest.raises(ValueError, match=message) as raised:
            gymnasium.make(f"quadpilot/{name}", **options)
        assert "\n" not in str(raised.value)
    # numpy's whole numbers and a controller's name are taken
    env = gymnasium.make("quadpilot/Waypoints-v0", waypoint_count=np.int64(3),
                         lookahead=np.int64(1), action="attitude", controller="pid").unwrapped
    env.reset(seed=0)
    assert env.targets.shape == (3, 3) and env.observation_space.shape == (25,)
