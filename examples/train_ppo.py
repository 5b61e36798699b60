"""Train stable-baselines3's PPO on planarm's vectorised Reach environment.

Not run in CI (``pip install 'planarm[gym,rl]'``: stable-baselines3 and PyTorch).

stable-baselines3 has its own vector-environment interface
(``stable_baselines3.common.vec_env.VecEnv``): it resets an environment in the same
step that ends its episode and passes the last observation in
``infos[i]["terminal_observation"]``. planarm's ``VectorReach`` is a Gymnasium
``VectorEnv`` that autoresets on the next step instead; :class:`SameStepReset`
below turns one into the other with the vector environment's partial reset
(``reset(options={"reset_mask": done})``), so all environments are still stepped
in one compiled call. It needs no stable-baselines3 and is what
``tests/test_gym.py`` checks; :func:`make_vec_env` wraps it in an SB3 ``VecEnv``.

PPO needs a bounded, normalised action: the policy acts in [-1, 1] and the
wrapper scales it to the torque limits.

Usage::

    python examples/train_ppo.py [--envs 64] [--steps 2000000] [--out ppo_reach.zip]
"""

from __future__ import annotations

import argparse

import numpy as np


class SameStepReset:
    """A planarm vector environment with stable-baselines3's reset semantics.

    ``step(actions)`` (actions in [-1, 1], (num_envs, n)) returns ``obs, rewards,
    dones, infos``: where an episode ended, ``obs`` is already the next episode's
    first observation and ``infos[i]`` holds ``terminal_observation`` and
    ``TimeLimit.truncated``.
    """

    def __init__(self, venv):
        self.venv = venv
        self.num_envs = venv.num_envs
        self.high = np.asarray(venv.single_action_space.high, dtype=np.float64)
        if not np.all(np.isfinite(self.high)):
            raise ValueError("SameStepReset: expected finite torque limits (PPO acts in "
                             "[-1, 1], scaled to them), got an unbounded action space")

    def reset(self, seed=None):
        obs, _ = self.venv.reset(seed=seed)
        return obs

    def step(self, actions):
        tau = np.clip(np.asarray(actions, dtype=np.float64), -1.0, 1.0) * self.high
        obs, rew, term, trunc, info = self.venv.step(tau)
        done = term | trunc
        infos = [{"distance": float(info["distance"][i])} for i in range(self.num_envs)]
        if done.any():
            for i in np.flatnonzero(done):
                infos[i]["terminal_observation"] = obs[i].copy()
                infos[i]["TimeLimit.truncated"] = bool(trunc[i] and not term[i])
            obs, _ = self.venv.reset(options={"reset_mask": done})
        return obs, rew, done, infos


def make_vec_env(num_envs: int = 64, seed: int = 0, **env_kwargs):
    """An SB3 ``VecEnv`` of ``num_envs`` ``planarm/Reach-v0`` environments."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env import VecEnv

    import planarm.gym

    inner = SameStepReset(planarm.gym.VectorReach(num_envs, **env_kwargs))
    n = inner.high.shape[0]

    class PlanarmVecEnv(VecEnv):
        def __init__(self):
            super().__init__(num_envs, inner.venv.single_observation_space,
                             gym.spaces.Box(-1.0, 1.0, (n,), dtype=np.float32))
            self._seed = seed
            self._actions = None

        def reset(self):
            return inner.reset(seed=self._seed).astype(np.float32)

        def step_async(self, actions):
            self._actions = actions

        def step_wait(self):
            obs, rew, done, infos = inner.step(self._actions)
            for info in infos:
                if "terminal_observation" in info:
                    info["terminal_observation"] = info["terminal_observation"].astype(
                        np.float32)
            return obs.astype(np.float32), rew.astype(np.float32), done, infos

        def close(self):
            inner.venv.close()

        def seed(self, seed=None):
            self._seed = seed
            return [None if seed is None else seed + i for i in range(num_envs)]

        def get_attr(self, attr_name, indices=None):
            return [getattr(inner.venv, attr_name)] * len(self._get_indices(indices))

        def set_attr(self, attr_name, value, indices=None):
            setattr(inner.venv, attr_name, value)

        def env_method(self, method_name, *args, indices=None, **kwargs):
            raise NotImplementedError(f"env_method({method_name!r}): the environments are "
                                      f"stepped together and have no methods of their own")

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False] * len(self._get_indices(indices))

    return PlanarmVecEnv()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", type=int, default=64, help="environments (default 64)")
    ap.add_argument("--steps", type=int, default=2_000_000,
                    help="environment steps in all (default 2,000,000)")
    ap.add_argument("--torque-limit", type=float, default=60.0,
                    help="torque limit [N m] (default 60)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="ppo_reach.zip", help="where to save the model")
    args = ap.parse_args(argv)
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    env = VecNormalize(VecMonitor(make_vec_env(args.envs, args.seed,
                                               torque_limit=args.torque_limit)),
                       norm_obs=True, norm_reward=True)
    model = PPO("MlpPolicy", env, n_steps=256, batch_size=4096, learning_rate=3e-4,
                gamma=0.995, seed=args.seed, verbose=1)
    model.learn(total_timesteps=args.steps)
    model.save(args.out)
    env.save(args.out.replace(".zip", "") + "_vecnormalize.pkl")
    print(f"saved {args.out}")


if __name__ == "__main__":
    main()
