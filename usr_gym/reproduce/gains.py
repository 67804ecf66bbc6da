"""Guidance gains chosen by the search of :mod:`usr_gym.reproduce.gain_search`.

The paper gives no ``k_s``, ``k_theta`` (Eq. 26) or ``K`` (Eq. 25). These values minimise the
search's ``effort-bounded`` objective on the search scenario (a sinusoid path, three starts, two
noise seeds, 53.745 s runs), which is not the scenario of Tables 5-7: ``J`` (settling time to
0.05 m + 100 s/m x RMSE of ``e_s``, with penalties) plus ``100 s x max(0, T / T_max - 1)``, with
``T`` the mean torque RMS over the search runs and ``T_max`` 1.25 times the project defaults'.
docs/gain-search.md gives the design and the measured results, including the ``unconstrained``
optimum (``J`` alone), which is not used: its ``k_theta`` at the bottom of the range makes Eq. 26
nearly a sign law whose heading offset chatters. They are dotted config keys, to be applied as
overrides::

    cfg = usr_gym.load_config(None, **SEARCHED_GAINS)

The project defaults (``rust/usr_core/src/sim/config.rs``, docs/model.md §3.2) are unchanged.
"""

from __future__ import annotations

from typing import Any

SEARCH_COMMAND = (
    "python -m usr_gym.reproduce.gain_search --out results/gain_search --seed 0 --threads 2"
)
"""The command that finds the values below (deterministic for its seed)."""

SEARCHED_GAINS_BY_READING: dict[str, dict[str, Any]] = {
    "tanh": {
        "heading.k_s": 1.6118949697157234,
        "heading.k_theta": 0.09585310507489815,
        "guidance.k_delta": 1516.1057711107612,
        "guidance.delta_max_factor": 5.274346475587225,
        "guidance.delta_min_factor": 0.6574502755930549,
        "guidance.tanh_exponent": 1.0,
        "guidance.delta_halved": False,
    },
    "tanh2": {
        "heading.k_s": 1.6118949697157234,
        "heading.k_theta": 0.09585310507489815,
        "guidance.k_delta": 1516.1057711107612,
        "guidance.delta_max_factor": 5.274346475587225,
        "guidance.delta_min_factor": 0.6574502755930549,
        "guidance.tanh_exponent": 2.0,
        "guidance.delta_halved": False,
    },
    "halved": {
        "heading.k_s": 1.2421022550378986,
        "heading.k_theta": 0.09088589779968778,
        "guidance.k_delta": 1543.6384609154888,
        "guidance.delta_max_factor": 2.7936717110808518,
        "guidance.delta_min_factor": 0.9935731385205491,
        "guidance.tanh_exponent": 1.0,
        "guidance.delta_halved": True,
    },
}
"""The ``effort-bounded`` best set under each reading of Eq. 25 (``tanh``, ``tanh^2``, the whole
expression halved), all five keys free."""

SEARCHED_GAINS_PAPER_BOUNDS_BY_READING: dict[str, dict[str, Any]] = {
    "tanh": {
        "heading.k_s": 1.8124408390195375,
        "heading.k_theta": 0.09284719486662671,
        "guidance.k_delta": 4703.963129650754,
        "guidance.delta_max_factor": 6.0,
        "guidance.delta_min_factor": 0.8,
        "guidance.tanh_exponent": 1.0,
        "guidance.delta_halved": False,
    },
    "tanh2": {
        "heading.k_s": 2.3388772450705817,
        "heading.k_theta": 0.2095797813987172,
        "guidance.k_delta": 14.92237842439335,
        "guidance.delta_max_factor": 6.0,
        "guidance.delta_min_factor": 0.8,
        "guidance.tanh_exponent": 2.0,
        "guidance.delta_halved": False,
    },
    "halved": {
        "heading.k_s": 0.9323608525182407,
        "heading.k_theta": 0.08529909180892284,
        "guidance.k_delta": 578.6480913311453,
        "guidance.delta_max_factor": 6.0,
        "guidance.delta_min_factor": 0.8,
        "guidance.tanh_exponent": 1.0,
        "guidance.delta_halved": True,
    },
}
"""The ``effort-bounded`` best set under each reading of Eq. 25 at the paper's look-ahead bounds
(``delta_max_factor = 6``, ``delta_min_factor = 0.8`` fixed; ``k_s``, ``k_theta``, ``K`` free),
where the readings differ."""

SEARCHED_GAINS: dict[str, Any] = dict(SEARCHED_GAINS_BY_READING["tanh"])
"""The chosen set: the lowest ``effort-bounded`` objective over all readings (the ``tanh``
reading)."""
