"""Train a PPO policy on ``quadpilot/Hover-v0`` with Stable-Baselines3, on the native vector
environment, and plot its learning curve against the scripted PD policy's return.

    pip install "quadpilot[gym]" stable-baselines3 matplotlib
    pip install torch --index-url https://download.pytorch.org/whl/cpu   # a CPU torch suffices
    python examples/train_ppo.py [--steps N] [--envs N] [--action rotor_speeds] [--out ppo-hover]

What it does:

1. Makes ``--envs`` Hover environments in one :class:`quadpilot.envs.HoverVectorEnv`
   (``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``) and adapts it to
   SB3's ``VecEnv`` with :class:`HoverSB3VecEnv`.  SB3 expects an environment to reset in the
   same step that ends its episode, with the last observation in ``terminal_observation`` and
   ``TimeLimit.truncated`` set on a time-out; the adapter resets just those environments with
   ``reset(options={"reset_mask": done})``, so no step is wasted on the native NEXT_STEP
   autoreset and the terminal observation is kept for bootstrapping.
2. Trains PPO (``MlpPolicy``) for ``--steps`` environment steps, logging after every rollout
   the mean return of the episodes that ended in it.
3. Flies the final policy deterministically, one ``gymnasium.make`` environment per seed, and
   the PD policy of ``examples/hover_pd.py`` on the same seeds as the reference.
4. Writes ``learning_curve.csv``, ``learning_curve.png``, ``evaluation.csv`` and the model
   (``ppo_hover.zip``) to ``--out``, a folder under the current directory by default.

The defaults (raw ``"rotor_speeds"``, 16 environments, 2 million steps, about 2.5 minutes on
two CPU cores) learn to hover: with these PPO settings the return climbs past the PD policy's
after about a million steps.  ``--action attitude`` (the controller's inner loop flies roll,
pitch, yaw and thrust) learns in about as many steps here but levels off a little lower.
"""

from __future__ import annotations

import argparse
import csv
import time
from collections import deque
from collections.abc import Sequence
from pathlib import Path
from typing import Any

# The ignores let the repository's mypy (which checks examples/ without torch and SB3) pass;
# with them installed the imports are typed and the ignores are unused.
import gymnasium
import numpy as np
import numpy.typing as npt
import torch  # type: ignore[import-not-found, unused-ignore]
from gymnasium.vector import VectorEnv
from hover_pd import fly as fly_pd  # examples/hover_pd.py, next to this script
from stable_baselines3 import PPO  # type: ignore[import-not-found, unused-ignore]
from stable_baselines3.common.callbacks import BaseCallback  # type: ignore[import-not-found, unused-ignore]
from stable_baselines3.common.vec_env import VecEnv  # type: ignore[import-not-found, unused-ignore]
from stable_baselines3.common.vec_env.base_vec_env import (  # type: ignore[import-not-found, unused-ignore]
    VecEnvIndices,
    VecEnvStepReturn,
)

import quadpilot.envs  # noqa: F401  (registers the ids)

ENV_ID = "quadpilot/Hover-v0"
EVAL_SEEDS = (0, 1, 2, 3, 4)


class HoverSB3VecEnv(VecEnv):  # type: ignore[misc, unused-ignore]
    """Hover-v0's native vector environment behind SB3's ``VecEnv`` interface.

    Every environment that ends its episode in a step is reset at once (through the native
    ``reset_mask``), and its info carries ``terminal_observation``, ``TimeLimit.truncated`` and
    SB3's ``episode`` record (return ``r``, length ``l``, wall time ``t``).  The episodes that
    ended since the last :meth:`pop_completed` are kept for the learning curve.
    """

    def __init__(self, num_envs: int, **options: Any) -> None:
        self.vector: VectorEnv = gymnasium.make_vec(
            ENV_ID, num_envs=num_envs, vectorization_mode="vector_entry_point", **options)
        super().__init__(num_envs, self.vector.single_observation_space,
                         self.vector.single_action_space)
        self._actions = np.zeros((num_envs, *(self.action_space.shape or ())), dtype=np.float64)
        self._returns = np.zeros(num_envs)
        self._lengths = np.zeros(num_envs, dtype=np.int64)
        self._start = time.perf_counter()
        self._completed: list[tuple[float, int, bool]] = []

    def reset(self) -> npt.NDArray[np.float64]:
        # SB3's seed(s) gives environment i the seed s + i, as the native reset(seed=s) does
        observations, _ = self.vector.reset(seed=self._seeds[0])
        self._reset_seeds()
        self._reset_options()
        self._returns[:] = 0.0
        self._lengths[:] = 0
        return np.asarray(observations, dtype=np.float64)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.float64)

    def step_wait(self) -> VecEnvStepReturn:
        observations, rewards, terminated, truncated, _ = self.vector.step(self._actions)
        rewards = np.asarray(rewards, dtype=np.float64)
        terminated = np.asarray(terminated, dtype=bool)
        truncated = np.asarray(truncated, dtype=bool)
        self._returns += rewards
        self._lengths += 1
        dones = terminated | truncated
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if dones.any():
            elapsed = round(time.perf_counter() - self._start, 6)
            for i in np.flatnonzero(dones):
                episode_return, length = float(self._returns[i]), int(self._lengths[i])
                infos[i] = {
                    "terminal_observation": np.array(observations[i], dtype=np.float64),
                    "TimeLimit.truncated": bool(truncated[i] and not terminated[i]),
                    "episode": {"r": episode_return, "l": length, "t": elapsed},
                }
                self._completed.append((episode_return, length, bool(terminated[i])))
            self._returns[dones] = 0.0
            self._lengths[dones] = 0
            # only the finished environments start afresh; the others' rows are unchanged
            observations, _ = self.vector.reset(options={"reset_mask": dones})
        return (np.asarray(observations, dtype=np.float64), rewards.astype(np.float32), dones,
                infos)

    def pop_completed(self) -> list[tuple[float, int, bool]]:
        """The (return, length, terminated) of the episodes ended since the last call."""
        completed, self._completed = self._completed, []
        return completed

    def close(self) -> None:
        self.vector.close()

    def _count(self, indices: VecEnvIndices) -> int:
        return len(list(self._get_indices(indices)))

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        # the environments share one object: its attribute stands for each of them
        return [getattr(self.vector, attr_name)] * self._count(indices)

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise NotImplementedError("the Hover environments share one vector object")

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None,
                   **method_kwargs: Any) -> list[Any]:
        raise NotImplementedError("the Hover environments share one vector object")

    def env_is_wrapped(self, wrapper_class: type[gymnasium.Wrapper],
                       indices: VecEnvIndices = None) -> list[bool]:
        return [False] * self._count(indices)


class LearningCurve(BaseCallback):  # type: ignore[misc, unused-ignore]
    """After every rollout: the steps so far, the mean return of the episodes ended in it and
    that of the last 100 episodes."""

    def __init__(self, env: HoverSB3VecEnv) -> None:
        super().__init__()
        self.env = env
        self.rows: list[dict[str, float]] = []
        self._recent: deque[float] = deque(maxlen=100)
        self._start = time.perf_counter()

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        completed = self.env.pop_completed()
        if not completed:
            return
        returns = np.array([c[0] for c in completed])
        self._recent.extend(returns.tolist())
        row = {"steps": float(self.num_timesteps), "episodes": float(len(completed)),
               "mean_return": float(returns.mean()), "std_return": float(returns.std()),
               "mean_return_last_100": float(np.mean(self._recent)),
               "mean_length": float(np.mean([c[1] for c in completed])),
               "terminated_fraction": float(np.mean([c[2] for c in completed])),
               "wall_s": time.perf_counter() - self._start}
        self.rows.append(row)
        print(f"{row['steps']:>9.0f} steps  {row['wall_s']:6.0f} s  "
              f"return {row['mean_return']:7.1f} ± {row['std_return']:5.1f}  "
              f"length {row['mean_length']:6.1f}  "
              f"terminated {row['terminated_fraction']:4.0%}  ({len(completed)} episodes)",
              flush=True)


def evaluate(model: PPO, action: str, seeds: Sequence[int]) -> list[float]:
    """The deterministic policy's return on one ``gymnasium.make`` environment per seed."""
    returns = []
    for seed in seeds:
        env = gymnasium.make(ENV_ID, action=action)
        observation, _ = env.reset(seed=seed)
        total, done = 0.0, False
        while not done:
            act, _ = model.predict(observation, deterministic=True)
            observation, reward, terminated, truncated, _ = env.step(act)
            total += float(reward)
            done = terminated or truncated
        env.close()
        returns.append(total)
    return returns


def plot(rows: list[dict[str, float]], pd_return: float, eval_returns: list[float],
         action: str, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = np.array([r["steps"] for r in rows]) / 1e6
    means = np.array([r["mean_return"] for r in rows])
    recent = np.array([r["mean_return_last_100"] for r in rows])
    figure, axes = plt.subplots(figsize=(7.0, 4.2), constrained_layout=True)
    axes.plot(steps, means, color="C0", lw=0.8, alpha=0.35,
              label="PPO: episodes ended in each rollout")
    axes.plot(steps, recent, color="C0", lw=1.8, label="PPO: last 100 episodes")
    axes.axhline(pd_return, color="k", ls="--", lw=1.0,
                 label=f"scripted PD policy ({pd_return:.0f}, seeds 0–4)")
    axes.plot([steps[-1]], [np.mean(eval_returns)], "o", color="C3",
              label=f"final PPO, deterministic ({np.mean(eval_returns):.0f}, seeds 0–4)")
    axes.set_xlabel("environment steps, millions (one step = 10 ms of flight)")
    axes.set_ylabel("mean episode return (per 10 s episode)")
    axes.set_title(f"PPO on quadpilot/Hover-v0, action={action!r}")
    axes.grid(alpha=0.3)
    axes.legend(loc="lower right", fontsize=8)
    figure.savefig(path, dpi=120)
    plt.close(figure)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--steps", type=int, default=2_000_000, help="environment steps")
    parser.add_argument("--envs", type=int, default=16, help="environments in the vector env")
    parser.add_argument("--action", default="rotor_speeds",
                        choices=("attitude", "thrust_rates", "rotor_speeds"))
    parser.add_argument("--out", type=Path, default=Path("ppo-hover"), help="output folder")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    torch.set_num_threads(1)
    args.out.mkdir(parents=True, exist_ok=True)
    env = HoverSB3VecEnv(args.envs, action=args.action)
    curve = LearningCurve(env)
    n_steps = max(64, 4096 // args.envs)  # about 4096 steps per rollout
    model = PPO("MlpPolicy", env, n_steps=n_steps, batch_size=512, n_epochs=5,
                learning_rate=3e-4, gamma=0.99, gae_lambda=0.95, clip_range=0.2,
                ent_coef=0.0, policy_kwargs={"net_arch": [64, 64], "log_std_init": -1.0},
                seed=args.seed, device="cpu", verbose=0)
    start = time.perf_counter()
    model.learn(total_timesteps=args.steps, callback=curve)
    train_s = time.perf_counter() - start
    env.close()
    model.save(args.out / "ppo_hover")

    eval_returns = evaluate(model, args.action, EVAL_SEEDS)
    pd_returns = [fly_pd(seed)[0] for seed in EVAL_SEEDS]
    pd_return = float(np.mean(pd_returns))

    with open(args.out / "learning_curve.csv", "w", newline="") as file:
        rows = csv.DictWriter(file, fieldnames=list(curve.rows[0]))
        rows.writeheader()
        rows.writerows(curve.rows)
    with open(args.out / "evaluation.csv", "w", newline="") as file:
        writer = csv.writer(file)
        writer.writerow(["seed", "ppo_return", "pd_return"])
        writer.writerows(zip(EVAL_SEEDS, eval_returns, pd_returns, strict=True))
    plot(curve.rows, pd_return, eval_returns, args.action, args.out / "learning_curve.png")

    print(f"trained {model.num_timesteps} steps in {train_s:.0f} s "
          f"({model.num_timesteps / train_s:.0f} steps/s)")
    print("deterministic PPO returns (seeds 0–4):", " ".join(f"{r:.1f}" for r in eval_returns))
    print("PD policy returns (seeds 0–4):        ", " ".join(f"{r:.1f}" for r in pd_returns))
    print(f"wrote {args.out}/learning_curve.csv, learning_curve.png, evaluation.csv, "
          "ppo_hover.zip")


if __name__ == "__main__":
    main()
