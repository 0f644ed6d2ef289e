"""`headscan view`: what is drawn is the model (tips equal the DGM, the column is L1 long, the tip
sits on its penetration while in contact), the files are valid, and bad input is one line."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pytest
from conftest import SHORT
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

from ocp import cli
from ocp.methods import optimal
from ocp.methods.solution import Solution
from ocp.model.functions import evaluate
from ocp.outputs.view import (
    arm_polyline,
    default_times,
    draw_instants,
    frame_indices,
    machine_geometry,
    sample_indices,
)
from ocp.task.planner import plan

angles = st.floats(-np.pi, np.pi)
joint_vectors = st.tuples(angles, st.floats(0.0, 1.5), angles, angles, angles).map(np.array)


@pytest.fixture(scope="module")
def solved(short_scenario):
    traj = plan(short_scenario)
    sol = optimal.solve(traj, short_scenario)
    assert sol.ok, sol.status
    return traj, sol


def short_args(root, out, *extra):
    args = ["view", str(root / "environment.toml"), "--out", str(out)]
    for s in SHORT:
        args += ["--set", s]
    return args + list(extra)


@settings(max_examples=200, deadline=None)
@given(q=joint_vectors)
def test_geometry_is_the_model(scenario, q):
    p, r = scenario.robot.params(), scenario.robot
    geo = machine_geometry(q, p, scenario.limits.d2)
    dgm = evaluate("dgm", q, p)
    x5 = evaluate("probe_axis", q, p)
    np.testing.assert_allclose(geo.tip, dgm[:3], rtol=0, atol=1e-12)
    np.testing.assert_allclose(arm_polyline(q, p)[-1], dgm[:3], rtol=0, atol=1e-12)
    # Carriage on the floor at d2 from the table axis, column L1 up, links L2..L4, probe on x5.
    foot, top = geo.column
    assert foot[2] == pytest.approx(0.0, abs=1e-12)
    assert np.hypot(*foot[:2]) == pytest.approx(abs(q[1]), abs=1e-12)
    np.testing.assert_allclose(top - foot, [0, 0, r.L1], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(np.diff(geo.links, axis=0), axis=1),
                               [r.L2, r.L3, r.L4], atol=1e-12)
    np.testing.assert_allclose(geo.probe_axis[1] - geo.probe_axis[0],
                               (geo.probe_axis[1] - geo.probe_axis[0]).dot(x5) * x5, atol=1e-12)
    np.testing.assert_allclose(geo.probe[1], geo.tip, atol=0)


def test_vectorised_polyline_equals_per_sample(scenario, solved):
    traj, sol = solved
    p = scenario.robot.params()
    ks = frame_indices(traj)
    many = arm_polyline(sol.Q[:, ks], p)
    assert many.shape == (len(ks), 5, 3)
    for n, k in enumerate(ks[::7]):
        np.testing.assert_array_equal(many[7 * n], arm_polyline(sol.Q[:, k], p))


def test_drawn_tips_equal_the_dgm(short_scenario, solved):
    traj, sol = solved
    p = short_scenario.robot.params()
    ks = sample_indices(traj, default_times(traj))
    assert len(ks) == 4 and len(set(ks)) == 4
    fig, drawn = draw_instants(short_scenario, traj, sol.Q, ks, sol.branch)
    try:
        assert len(fig.axes) == 4
        for k, art in zip(ks, drawn, strict=True):
            links = np.array(art["links"].get_data_3d()).T
            tip = evaluate("dgm", sol.Q[:, k], p)[:3]
            np.testing.assert_allclose(links[-1], tip, rtol=0, atol=1e-12)
            origins = evaluate("frame_origins", sol.Q[:, k], p).reshape(3, 6).T
            np.testing.assert_allclose(links, origins[2:], rtol=0, atol=1e-12)
            probe = np.array(art["probe"].get_data_3d()).T
            np.testing.assert_allclose(probe[-1], tip, rtol=0, atol=1e-12)
            if traj.contact[k]:  # the model's tip is on the head's penetration (ocp.head)
                C = traj.points[int(traj.penetration[k])].C
                np.testing.assert_allclose(links[-1], C, atol=1e-9)
    finally:
        plt.close(fig)


@pytest.mark.slow
def test_animation_frames_draw_the_dgm(tmp_path, short_scenario, solved):
    from ocp.outputs.view import animate

    traj, sol = solved
    p = short_scenario.robot.params()
    seen = []
    path = tmp_path / "a.gif"
    n = animate(short_scenario, traj, sol.Q, path, sol.branch, quiet=True,
                on_frame=lambda k, geo: seen.append((k, geo.tip)))
    assert n == len(seen) == len(frame_indices(traj)) > 1
    ks = np.array([k for k, _ in seen])
    np.testing.assert_allclose(np.array([t for _, t in seen]),
                               evaluate("dgm", sol.Q[:, ks], p)[:3].T, rtol=0, atol=1e-12)
    assert np.all(np.diff(ks) > 0) and ks[-1] == traj.samples - 1


@pytest.mark.slow
def test_view_writes_png_and_gif(tmp_path, root, capsys):
    out = tmp_path / "pictures"
    assert cli.main(short_args(root, out, "--animate", "--quiet")) == 0
    assert capsys.readouterr().err == ""
    assert sorted(p.name for p in out.iterdir()) == ["inspection.gif", "view.png"]
    assert (out / "view.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "inspection.gif").read_bytes()[:6] == b"GIF89a"
    with Image.open(out / "view.png") as im:
        assert im.format == "PNG" and min(im.size) > 500
    with Image.open(out / "inspection.gif") as im:
        assert im.format == "GIF" and im.n_frames > 1
        assert im.info["duration"] == 100  # 10 fps


def test_view_times_and_progress(tmp_path, root, capsys):
    out = tmp_path / "pictures"
    assert cli.main(short_args(root, out, "--times", "0, 14.5")) == 0
    err = capsys.readouterr().err
    assert "wrote" in err and "inspection.gif" not in err
    assert sorted(p.name for p in out.iterdir()) == ["view.png"]


@pytest.mark.parametrize("times", ["1,abc", "-1", "0,1e6", "nan", "1,,2"])
def test_bad_times_is_one_line_exit_2(tmp_path, root, capsys, times):
    out = tmp_path / "pictures"
    assert cli.main(short_args(root, out, "--times", times)) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--times" in err
    assert not out.exists()


def test_failed_solution_is_not_drawn(tmp_path, root, capsys, monkeypatch):
    def failing(traj, scenario, quiet=True):
        return Solution("ocp", (1, 1), np.full((5, traj.samples), np.nan),
                        "Infeasible_Problem_Detected", False, 0.0)

    monkeypatch.setattr(optimal, "solve", failing)
    out = tmp_path / "pictures"
    assert cli.main(short_args(root, out, "--animate", "--quiet")) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Infeasible_Problem_Detected" in err
    assert not out.exists()
    # An earlier run's picture in the folder is not left to pass for this run's; the folder's
    # other files are kept.
    out.mkdir()
    for name in ("view.png", "inspection.gif", "notes.txt"):
        (out / name).write_text("earlier")
    assert cli.main(short_args(root, out, "--quiet")) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "(removed the earlier view.png)" in err, err
    assert sorted(p.name for p in out.iterdir()) == ["inspection.gif", "notes.txt"]


def test_out_that_is_a_file_is_one_line_exit_2(tmp_path, root, capsys):
    (tmp_path / "file").write_text("x")
    assert cli.main(short_args(root, tmp_path / "file", "--quiet")) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not a directory" in err
    assert cli.main(short_args(root, tmp_path / "file" / "sub", "--quiet")) == 2
    assert capsys.readouterr().err.count("\n") == 1
