"""The parts of an SB3 ``VecEnv`` that a natively batched simulator shares (robot-agnostic).

A batched simulator steps all ``num_envs`` robots as one array, so there are no sub-environments
to reach one by one: attribute and method calls go to the batched env itself, once per index
asked for, and nothing is ever wrapped.
"""

from __future__ import annotations

from typing import Any


class BatchedVecEnvMixin:
    """``close``/``get_attr``/``set_attr``/``env_method``/``env_is_wrapped`` of a batched
    ``VecEnv`` (mix in before ``stable_baselines3``'s ``VecEnv``)."""

    num_envs: int

    def close(self) -> None:
        pass

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self, attr_name) for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *args, indices=None, **kwargs) -> list[Any]:
        return [getattr(self, method_name)(*args, **kwargs) for _ in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def _indices(self, indices):
        if indices is None:
            return range(self.num_envs)
        return [indices] if isinstance(indices, int) else indices
