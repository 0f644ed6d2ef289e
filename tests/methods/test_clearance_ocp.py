"""The OCP with a head clearance and torque ratings: both hold on every sample, recomputed from
the trajectory CSV with an independent model (Pinocchio) and the brute-force distance."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest
from conftest import OUTER, SHORT
from reference import brute_force, pinocchio_model, rnea

from ocp import cli
from ocp.base.scenario import load
from ocp.outputs.tables import read_csv

LIMITS = ["limits.head_clearance=0.08", "limits.tau3_max=12.5", "limits.tau4_max=8.3",
          "limits.tau5_max=1.0"]


@pytest.fixture(scope="module")
def solved(tmp_path_factory, root):
    out = tmp_path_factory.mktemp("clearance") / "out"
    args = ["solve", str(root / "environment.toml"), "--out", str(out), "--quiet",
            "--no-figures"]
    for s in [*OUTER, *LIMITS]:
        args += ["--set", s]
    assert cli.main(args) == 0
    return out, load(root / "environment.toml", [*OUTER, *LIMITS])


def joint_centres(robot, Q: np.ndarray, ks: np.ndarray) -> np.ndarray:
    """O2, O3, O4 (the axes of joints 3, 4, 5) at samples ks from Pinocchio: (len(ks), 3, 3)."""
    model, _ = pinocchio_model(robot)
    data = model.createData()
    out = []
    for k in ks:
        pin.forwardKinematics(model, data, Q[:, k])
        out.append([data.oMi[j].translation.copy() for j in (3, 4, 5)])
    return np.array(out)


def test_ocp_keeps_the_clearance_and_the_ratings_on_every_sample(solved):
    out, sc = solved
    s = json.loads((out / "summary.json").read_text())["methods"]["ocp"]
    assert s["ok"] and s["within_limits"], s["status"]
    c = read_csv(out / "trajectory_ocp.csv")
    Q = np.vstack([c[n] for n in ("theta1", "d2", "theta3", "theta4", "theta5")])
    tau = np.vstack([c["tau3"], c["tau4"], c["tau5"]])
    ratings = np.array([sc.limits.tau3_max, sc.limits.tau4_max, sc.limits.tau5_max])
    assert (np.abs(tau) <= ratings[:, None] * (1 + 1e-9)).all()
    assert np.abs(tau[1]).max() >= 0.999 * ratings[1]  # the rating of joint 4 binds
    # The samples nearest the limits, and some at random, recomputed independently.
    rng = np.random.default_rng(0)
    ks = np.unique(np.r_[np.argsort(c["clearance"])[:20], np.argsort(-np.abs(tau[1]))[:5],
                         rng.choice(Q.shape[1], 20, replace=False)])
    F = np.vstack([c["fx"], c["fy"], c["fz"]])
    for k in ks:
        ref = rnea(sc.robot, Q[:, k], np.zeros(5), np.zeros(5), F[:, k])[2:]
        np.testing.assert_allclose(ref, tau[:, k], atol=1e-9)
    head = (sc.head.a, sc.head.b, sc.head.d)
    centres = joint_centres(sc.robot, Q, ks)
    least = np.array([min(brute_force(float(np.hypot(p[0], p[1])), float(p[2]), head)
                          for p in pts) for pts in centres])
    np.testing.assert_allclose(least, c["clearance"][ks], atol=1e-8)
    assert least.min() >= 0.08 - 1e-8
    assert least.min() <= 0.08 + 1e-3  # the clearance binds


def test_an_impossible_clearance_is_infeasible_with_time_and_penetration(root, tmp_path,
                                                                         capsys):
    """Under a flatter head (b = 0.4 m) no d2 keeps the arm 9 cm from it: the OCP names the
    limit, the time and the penetration."""
    args = ["solve", str(root / "environment.toml"), "--out", str(tmp_path / "o"), "--quiet",
            "--no-figures", "--method", "ocp", "--set", "head.b=0.4",
            "--set", "limits.head_clearance=0.09"]
    for s in SHORT:
        args += ["--set", s]
    assert cli.main(args) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "infeasible" in err[0] and "head clearance" in err[0]
    assert "penetration 0" in err[0] and "t = " in err[0]


@pytest.mark.parametrize("value", ["0.095", "0.0949995", "0.1"])
def test_a_clearance_of_l4_or_more_is_refused_naming_l4(root, tmp_path, capsys, value):
    """With the probe along the normal the wrist centre is L4 = 0.095 m from the surface in
    contact, whatever d2 is: a limit of L4 left its row at 0 give or take rounding (the valid
    set split into hundreds of slivers per sample, and the solvers failed), more is never met.
    Either is refused before any work, one line, exit 2; just below it is solved."""
    args = ["solve", str(root / "environment.toml"), "--out", str(tmp_path / "o"), "--quiet",
            "--no-figures", "--method", "ocp", "--set", f"limits.head_clearance={value}"]
    for s in SHORT:
        args += ["--set", s]
    assert cli.main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "robot.L4 = 0.095 m" in err[0] and "head_clearance" in err[0]
    assert not (tmp_path / "o").exists()
    args[args.index(f"limits.head_clearance={value}")] = "limits.head_clearance=0.0949"
    assert cli.main(args) == 0
