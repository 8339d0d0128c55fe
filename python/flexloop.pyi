"""flexloop: the offline simulation, the paper's section 3.1 analysis and
single sweep points of the flexloop flexible-arm controller (docs/python.md).

Bad input raises ValueError with the one-line message the CLI prints after
``error: ``; a failure while running raises RuntimeError. Every function
releases the GIL while it computes.
"""

import os
from typing import Any, Union

import numpy as np
import numpy.typing as npt

__version__: str
DEFAULT_CASE: str
"""The case the CLI runs when none is named."""

Scenario = Union[dict[str, Any], str, "os.PathLike[str]"]
"""A dict with the TOML file's structure, or a str: TOML text if it holds a
newline, a file path if it ends in ".toml" or holds a "/", else a built-in
case's name (see presets()); or an os.PathLike (a file path)."""

def simulate(scenario: Scenario) -> dict[str, npt.NDArray[Any]]:
    """Runs a scenario offline, as ``flexloop sim`` does, and returns its
    trajectory, one row per control period:

    - "t_s": (n,) time, s
    - "q", "qd", "q_des", "qd_des": (n, 3) joint angles and rates, measured
      and desired
    - "qf", "qfd": (n, 8 NE) the plant's flexible coordinates and rates
    - "tip", "tip_vel", "tip_des", "tip_vel_des": (n, 3) tip position and
      velocity, measured and desired, m and m/s
    - "torque": (n, 3) joint torques applied, N m
    - "stage": (n,) uint8, 1 tracking, 2 impedance
    - "plant_mode": (n,) uint8, 0 controller, 1 safe mode, 2 resuming
    - "link2_tip_v", "link2_tip_v_rate", "link3_tip_slope",
      "link3_tip_slope_rate": (n,) the deflections of paper Fig. 4

    The values are trajectory.csv's, bit for bit.
    """

def simulate_with_summary(
    scenario: Scenario,
) -> tuple[dict[str, npt.NDArray[Any]], dict[str, Any]]:
    """As simulate(), and also the run's summary: the dict ``flexloop sim``
    writes as summary.json, with the same keys and values (case, mode
    "offline", meshes, cycles, the plant's guard, the controller's figures,
    the tracking errors and the whole scenario)."""

def analyze(
    mass_scale: float = 1.0,
    stiffness_scale: float = 1.25,
    elements: int = 2,
    samples: int = 201,
) -> dict[str, Any]:
    """The paper's section 3.1 along the built-in cases' helix for a computed
    model with these scales: the dict ``flexloop analyze --json`` prints
    (mass_scale, stiffness_scale, elements_per_link, min_lambda_closed_loop,
    at_t_s, lambda_min_w_there, positive_definite_along_path, and "samples",
    a list of {t_s, lambda_min_closed_loop, lambda_min_w})."""

def presets() -> list[str]:
    """The names of the built-in cases, in order."""

def preset(name: str) -> dict[str, Any]:
    """A built-in case as a scenario dict with every key filled in, to change
    and pass to simulate()."""

SWEEP_COLUMNS: list[str]
"""The columns of ``flexloop sweep``'s points.csv, in order: the keys of
sweep_point()'s dict."""

def sweep_point(
    scenario: Scenario,
    mass_scale: float,
    stiffness_scale: float,
    compensator: bool,
) -> dict[str, Any]:
    """One point of a sweep: `scenario` with the computed model's mass and
    stiffness scaled and the robust compensator on or off, simulated to its
    end or to divergence (a non-finite state, a deflection beyond 0.5 m, a
    plant step refused), and the section 3.1 analysis of that model. The
    dict holds SWEEP_COLUMNS: mass_scale, stiffness_scale, compensator,
    peak_tip_error_m, final_tip_error_m, peak_joint_error_deg,
    peak_deflection_m, diverged, diverged_at_s (None if bounded),
    simulated_s, phi_max_rad_s2, analysis_min_eigenvalue, analysis_at_s,
    analysis_positive. The same numbers as that point's row of
    ``flexloop sweep``. Divergence is a result; a point whose scenario does
    not build raises ValueError."""

def sweep_grid(
    mass: str = "0.3:1.7:29",
    stiffness: str = "0.5:1.5:21",
    compensator: str = "both",
) -> list[tuple[float, float, bool]]:
    """The points of ``flexloop sweep --mass M --stiffness S --compensator
    C`` (ranges LO:HI:N or one value; compensator "on", "off" or "both"), in
    its order, as (mass_scale, stiffness_scale, compensator): the same
    floats, bit for bit. Bad ranges raise ValueError with the CLI's
    message."""

def sweep_csv(results: list[dict[str, Any]]) -> str:
    """points.csv as ``flexloop sweep`` writes it: the header and one line
    per result (sweep_point()'s dicts), the same text for the same values."""
