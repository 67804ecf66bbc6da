"""Type stubs of the compiled extension ``usr_gym._core`` (checked against it by
``mypy.stubtest`` in tests/test_stubs.py)."""

from typing import Any, Literal, TypedDict, final

import numpy as np
import numpy.typing as npt

__all__ = [
    "BatchSimulator",
    "__version__",
    "channels",
    "default_config_json",
    "fixed_time_bounds",
    "lemma4_settling",
    "metric_names",
    "observer_analysis",
    "param_specs",
    "simulate",
    "validate_config_json",
]

__version__: str

def default_config_json() -> str: ...
def validate_config_json(config_json: str) -> str: ...
def metric_names() -> list[str]: ...
def channels() -> list[tuple[str, str, str]]: ...
def simulate(
    config_json: str, duration: float, record_every: int = 1, seed: int = 0
) -> tuple[dict[str, np.ndarray], dict[str, Any]]: ...
def lemma4_settling(gains_json: str, z0s: list[float]) -> list[tuple[float, float]]: ...
def fixed_time_bounds(gains_json: str) -> list[tuple[str, float]]: ...
def observer_analysis(config_json: str) -> dict[str, Any]: ...

# the rows of param_specs() (plain dicts at run time)
_ActionRangeRow = TypedDict(  # noqa: UP013
    "_ActionRangeRow", {"lo": float, "hi": float, "scale": Literal["linear", "log"]}
)
_ParamSpecRow = TypedDict(  # noqa: UP013
    "_ParamSpecRow",
    {
        "key": str,
        "section": str,
        "field": str,
        "name": str,
        "unit": str,
        "kind": Literal["real", "bool"],
        "lo": float,
        "hi": float,
        "lo_open": bool,
        "hi_open": bool,
        "allowed": str,
        "action": _ActionRangeRow | None,
        "default": float | None,
        "paper": float | None,
        "paper_source": str | None,
        "description": str,
    },
)

def param_specs() -> list[_ParamSpecRow]: ...

@final
class BatchSimulator:
    def __new__(
        cls, config_json: str, num_envs: int, seed: int = 0, num_threads: int | None = None
    ) -> BatchSimulator: ...
    def get_state(self) -> bytes: ...
    @staticmethod
    def from_state(state: bytes, num_threads: int | None = None) -> BatchSimulator: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def n_joints(self) -> int: ...
    @property
    def dt(self) -> float: ...
    @property
    def num_threads(self) -> int: ...
    @property
    def config_json(self) -> str: ...
    def step(self, n_steps: int) -> None: ...
    def reset(self, mask: npt.NDArray[np.bool_] | None = None, seed: int | None = None) -> None: ...
    def set_params(self, name: str, values: npt.NDArray[np.float64]) -> None: ...
    def get_params(self, name: str) -> npt.NDArray[np.float64]: ...
    def clear_metrics(self) -> None: ...
    def clear_interval_metrics(self) -> None: ...
    def reconfigure(
        self, index: int, config_json: str, seed: int | None = None, stream: int | None = None
    ) -> None: ...
    def metrics(self, window: str = "episode") -> dict[str, np.ndarray]: ...
    def state(self, curvature_horizon: float = 3.0) -> dict[str, np.ndarray]: ...
    def link_positions(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
    def diverged_reasons(self) -> list[str | None]: ...
    def path_points(
        self, index: int = 0
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
