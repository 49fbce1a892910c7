"""Any Gymnasium ``VectorEnv`` as a stable-baselines3 ``VecEnv``: :func:`to_sb3`.

SB3 2.x refuses Gymnasium's vector envs (``gym.make_vec(..., "sync")`` and native ones such as
``TurniLinear-v0``'s alike: "not a Gymnasium environment"). The two APIs differ in three places, which the
adapter translates:

* **Resets.** SB3 resets a finished sub-env in the same ``step`` call, returns the reset observation and
  puts the last one in ``infos[i]["terminal_observation"]``. Gymnasium has three autoreset modes
  (``env.metadata["autoreset_mode"]``): ``SAME_STEP`` (the final observation is in
  ``infos["final_obs"]``), ``NEXT_STEP`` (the default: the *next* step resets and ignores its action) and
  ``DISABLED`` (the caller resets). For ``NEXT_STEP`` and ``DISABLED`` the adapter resets the finished
  sub-envs at once with ``reset(options={"reset_mask": done})`` — Gymnasium's ``SyncVectorEnv`` and
  ``AsyncVectorEnv`` take it — or, when every sub-env finished together, with a plain ``reset()``
  (what a ``NEXT_STEP`` env's autoreset does itself; native vector envs without ``reset_mask`` support
  need only this when all their sub-envs end together, as TurniLinear-v0's do).
* **Infos.** Gymnasium gives one dict of arrays with ``_key`` masks; SB3 wants a list of ``num_envs``
  dicts. ``TimeLimit.truncated`` is set as SB3's own ``DummyVecEnv`` sets it.
* **Seeds.** ``VecEnv.seed(s)`` (SB3 calls it with the agent's seed) becomes ``reset(seed=[s, s+1, ...])``
  at the next reset, as ``DummyVecEnv`` seeds its sub-envs.

Wrap the result in SB3's ``VecMonitor`` for episode statistics (``turni train`` does).
"""

from __future__ import annotations

from typing import Any

import numpy as np


def to_sb3(vector_env: Any) -> Any:
    """An SB3 ``VecEnv`` that steps ``vector_env`` (any ``gymnasium.vector.VectorEnv``, any autoreset mode).

    ``vector_env`` must have Box/Discrete single spaces (SB3's policies need them); the adapter owns it
    (``close()`` closes it). Example::

        envs = gym.make_vec("TurniLinear-v0", num_envs=64, vectorization_mode="vector_entry_point")
        model = PPO("MlpPolicy", VecMonitor(to_sb3(envs)), n_steps=64)
    """
    from gymnasium.vector import VectorEnv

    if not isinstance(vector_env, VectorEnv):
        raise TypeError(
            "to_sb3 needs a gymnasium.vector.VectorEnv (e.g. gym.make_vec(...)), "
            f"got {type(vector_env).__name__}"
        )
    return _adapter_class()(vector_env)


_ADAPTER: Any = None


def _adapter_class() -> Any:
    """The adapter class, defined on first use so that SB3 (and torch) load only when it is needed."""
    global _ADAPTER
    if _ADAPTER is None:
        from stable_baselines3.common.vec_env import VecEnv

        class GymnasiumVecEnv(VecEnv):  # type: ignore[misc]
            __doc__ = _DOC

            def __init__(self, env: Any) -> None:
                from gymnasium.vector import AutoresetMode

                self.env = env
                mode = env.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP)
                self.autoreset_mode = AutoresetMode(mode) if isinstance(mode, str) else mode
                self._same_step = self.autoreset_mode == AutoresetMode.SAME_STEP
                super().__init__(env.num_envs, env.single_observation_space, env.single_action_space)
                self._actions: np.ndarray | None = None

            def reset(self) -> Any:
                seeds = self._seeds if any(s is not None for s in self._seeds) else None
                options = self._options[0] if self._options[0] else None
                obs, infos = self.env.reset(seed=seeds, options=options)
                self.reset_infos = _split_infos(infos, self.num_envs)
                self._reset_seeds()
                self._reset_options()
                return obs

            def step_async(self, actions: np.ndarray) -> None:
                self._actions = actions

            def step_wait(self) -> Any:
                obs, rewards, terminated, truncated, infos = self.env.step(self._actions)
                terminated, truncated = np.asarray(terminated, bool), np.asarray(truncated, bool)
                dones = terminated | truncated
                final_obs = infos.get("final_obs") if self._same_step else None
                final_info = infos.get("final_info") if self._same_step else None
                out = _split_infos({k: v for k, v in infos.items() if k not in _FINAL_KEYS}, self.num_envs)
                if self._same_step and final_info is not None:  # the final step's infos, per env
                    for i, info in enumerate(_split_infos(final_info, self.num_envs)):
                        if dones[i]:
                            out[i] = {**out[i], **info}
                obs = np.array(obs, copy=True)
                for j in np.flatnonzero(dones):
                    last = final_obs[j] if final_obs is not None else obs[j].copy()
                    out[j]["terminal_observation"] = last
                    out[j]["TimeLimit.truncated"] = bool(truncated[j] and not terminated[j])
                for i in range(self.num_envs):
                    out[i].setdefault("TimeLimit.truncated", False)
                if dones.any() and not self._same_step:
                    if dones.all():
                        reset_obs, reset_info = self.env.reset()
                    else:
                        reset_obs, reset_info = self.env.reset(options={"reset_mask": dones.copy()})
                    obs[dones] = np.asarray(reset_obs)[dones]
                    for i, info in enumerate(_split_infos(reset_info, self.num_envs)):
                        if dones[i]:
                            self.reset_infos[i] = info
                return obs, np.asarray(rewards, dtype=np.float32), dones, out

            def close(self) -> None:
                self.env.close()

            def _values(self, name: str, indices: Any) -> list[Any]:
                index = list(self._get_indices(indices))
                if hasattr(self.env, "get_attr"):  # Sync/AsyncVectorEnv: one value per sub-env
                    values = self.env.get_attr(name)
                    return [values[i] for i in index]
                return [getattr(self.env, name)] * len(index)

            def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
                return self._values(attr_name, indices)

            def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
                index = list(self._get_indices(indices))
                if hasattr(self.env, "set_attr"):  # Sync/AsyncVectorEnv: one value per sub-env
                    values = list(self.env.get_attr(attr_name)) if len(index) < self.num_envs else []
                    values = values or [value] * self.num_envs
                    for i in index:
                        values[i] = value
                    self.env.set_attr(attr_name, values)
                else:
                    setattr(self.env, attr_name, value)

            def env_method(
                self, method_name: str, *args: Any, indices: Any = None, **kwargs: Any
            ) -> list[Any]:
                if hasattr(self.env, "call"):
                    values = self.env.call(method_name, *args, **kwargs)
                    return [values[i] for i in self._get_indices(indices)]
                return [getattr(self.env, method_name)(*args, **kwargs)]

            def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
                return [False] * len(list(self._get_indices(indices)))

            def get_images(self) -> list[Any]:
                frames = self.env.render()
                return list(frames) if frames is not None else []

        _ADAPTER = GymnasiumVecEnv
    return _ADAPTER


_DOC = """SB3 ``VecEnv`` over a Gymnasium ``VectorEnv`` (:mod:`agents.rl.vec_env`); made by :func:`to_sb3`."""
_FINAL_KEYS = ("final_obs", "_final_obs", "final_info", "_final_info")


def _split_infos(infos: dict[str, Any], n: int) -> list[dict[str, Any]]:
    """Gymnasium's vector infos (dict of arrays, ``_key`` masks) -> n per-env dicts (SB3's form)."""
    out: list[dict[str, Any]] = [{} for _ in range(n)]
    for key, value in infos.items():
        if key.startswith("_"):
            continue
        mask = infos.get(f"_{key}")
        for i in range(n):
            if mask is not None and not mask[i]:
                continue
            if isinstance(value, dict):
                sub = _split_infos(value, n)[i]
                if sub:
                    out[i][key] = sub
            else:
                out[i][key] = value[i]
    return out
