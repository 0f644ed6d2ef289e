"""Shared fixtures: the default scenario and its 3 kg payload variant."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).parent))

import numpy as np  # noqa: E402

from ocp.base.scenario import Scenario, load  # noqa: E402


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT


@pytest.fixture(scope="session")
def scenario() -> Scenario:
    return load(ROOT / "environment.toml")


@pytest.fixture(scope="session")
def payload_scenario() -> Scenario:
    return load(ROOT / "environment.toml", ["robot.payload_mass=3"])


SHORT = [
    "penetrations.cx=[0.4720, 0.3540, 0.7080]",
    "penetrations.cy=[0.0, 0.2044, 0.0]",
]
#: The outer penetrations, where the torque-optimal elbow comes within 4.3 cm of the head: with
#: 8 cm the clearance binds, and so does the elbow's rating (8.31 N m without it).
OUTER = ["penetrations.cx=[1.1800, 1.4160, 1.2980]", "penetrations.cy=[0.0, 0.0, 0.2044]"]


@pytest.fixture(scope="session")
def short_scenario() -> Scenario:
    """Three penetrations of the report: a trajectory of about 15 s."""
    return load(ROOT / "environment.toml", SHORT)


def igm_inputs(scenario: Scenario, seed: int, branch: tuple[int, int]) -> tuple:
    """Random IGM inputs (X, d2, si, sj, p), reachable or not, the link lengths scaled by
    0.5-1.5, and the IGM's pose there (CasADi's generated igm: theta1..theta5, c4)."""
    from ocp.model.functions import function
    from ocp.model.poses import branch_signs

    rng = np.random.default_rng(seed)
    p = scenario.robot.params().copy()
    p[:4] *= rng.uniform(0.5, 1.5, 4)
    X = np.array([rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5), rng.uniform(0.5, 2.5),
                  rng.uniform(-4, 4)])
    d2 = rng.uniform(-0.5, 2.0)
    si, sj = branch_signs(branch)
    q = np.array(function("igm")(X, d2, si, sj, p)).ravel()
    return (X, d2, si, sj, p), q
