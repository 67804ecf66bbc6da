"""Guidance gains chosen by the search of :mod:`usr_gym.reproduce.gain_search`.

The paper gives no ``k_s``, ``k_theta`` (Eq. 26) or ``K`` (Eq. 25). These values minimise the
search objective (settling time to 0.05 m + 100 s/m x RMSE of ``e_s``, with penalties) on the
search scenario (a sinusoid path, three starts, two noise seeds, 53.745 s runs), which is not the
scenario of Tables 5-7; docs/gain-search.md gives the design and the measured results. They are
dotted config keys, to be applied as overrides::

    cfg = usr_gym.load_config(None, **SEARCHED_GAINS)

The project defaults (``rust/usr_core/src/config.rs``, docs/model.md §3.2) are unchanged. The
objective has no effort term: the chosen ``k_theta`` (0.011 rad) makes Eq. 26 nearly a sign law,
and on the default scenario it costs 3.8 times the defaults' torque RMS (docs/gain-search.md).
"""

from __future__ import annotations

from typing import Any

SEARCH_COMMAND = "python -m usr_gym.reproduce.gain_search --out results/gain_search --seed 0"
"""The command that found the values below (deterministic for its seed)."""

SEARCHED_GAINS_BY_READING: dict[str, dict[str, Any]] = {
    "tanh": {
        "heading.k_s": 2.140705166796842,
        "heading.k_theta": 0.011009089201435104,
        "guidance.k_delta": 380.4124799604213,
        "guidance.delta_max_factor": 6.945108230115824,
        "guidance.delta_min_factor": 1.4577254086889322,
        "guidance.tanh_exponent": 1.0,
        "guidance.delta_halved": False,
    },
    "tanh2": {
        "heading.k_s": 2.1182255798670524,
        "heading.k_theta": 0.011827273417201769,
        "guidance.k_delta": 515.133587273351,
        "guidance.delta_max_factor": 6.672053915571784,
        "guidance.delta_min_factor": 1.3918922823771767,
        "guidance.tanh_exponent": 2.0,
        "guidance.delta_halved": False,
    },
    "halved": {
        "heading.k_s": 2.3790610543405544,
        "heading.k_theta": 0.010000000000000004,
        "guidance.k_delta": 2.6808363162249407,
        "guidance.delta_max_factor": 7.31178812556369,
        "guidance.delta_min_factor": 0.8893502545618462,
        "guidance.tanh_exponent": 1.0,
        "guidance.delta_halved": True,
    },
}
"""The best set under each reading of Eq. 25 (``tanh``, ``tanh^2``, the whole expression
halved), from the same search."""

SEARCHED_GAINS: dict[str, Any] = dict(SEARCHED_GAINS_BY_READING["tanh"])
"""The chosen set: the lowest objective over all readings (the ``tanh`` reading, the project's
default reading of Eq. 25)."""
