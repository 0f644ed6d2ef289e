"""write_png: the pixels matplotlib's own PNG writer gives, in a smaller, faster file."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from ocp.outputs import figures
from ocp.outputs.figures import DPI, pyplot, write_png
from ocp.task.planner import plan


@pytest.mark.parametrize("opaque", [True, False])
def test_write_png_gives_savefigs_pixels(tmp_path, opaque):
    """Against fig.savefig's PNG, pixel for pixel: RGB where the figure is opaque, RGBA (the
    transparency kept) where it is not."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(4.3, 2.7))   # sizes whose pixels are not whole at DPI
    t = np.linspace(0.0, 10.0, 2000)
    ax.plot(t, np.sin(t) * np.exp(-t / 5), lw=1.2, label="a line")
    ax.fill_between(t, 0, np.cos(t), alpha=0.3)
    ax.set_title("α, d2 [m]")
    ax.legend()
    if not opaque:
        fig.patch.set_alpha(0.0)
    fig.savefig(tmp_path / "savefig.png", dpi=DPI)
    write_png(fig, tmp_path / "ours.png", DPI)
    plt.close(fig)
    with Image.open(tmp_path / "savefig.png") as a, Image.open(tmp_path / "ours.png") as b:
        assert b.mode == ("RGB" if opaque else "RGBA")
        assert a.size == b.size
        assert np.array_equal(np.asarray(a.convert("RGBA")), np.asarray(b.convert("RGBA")))
        assert b.info["dpi"] == pytest.approx((DPI, DPI), abs=0.01)
        assert b.info["Software"].startswith("Matplotlib")


def _figures(traj, scenario, rng, names: tuple[str, ...], path) -> dict[str, np.ndarray]:
    """Each figure of the report drawn with curves of ``names`` on random data: its pixels."""
    n = traj.samples

    def walk(*shape):
        return np.cumsum(rng.normal(0, rng.uniform(0.01, 1.0), (*shape, n)), axis=-1)

    tau = {name: walk(3) for name in names}
    d2 = {name: 0.7 + 0.1 * walk() / n**0.5 for name in names}
    jobs = {
        "fig09": lambda p: figures.fig09_perturbation(
            traj, walk() ** 2, walk(int(rng.integers(2, 5))).T ** 2, "case", 3, p),
        "torques": lambda p: figures.fig_torques(traj, tau, f"title {rng.random()}", p),
        "fig12": lambda p: figures.fig12_static_vs_dynamic(
            traj, tau[names[0]], tau[names[-1]], "case",
            {"v_max": 0.1, "a_max": 0.1, "largest_difference_Nm": rng.random(),
             "largest_difference_away_from_switches_Nm": rng.random(),
             "away_from_switches_window_s": 0.05}, p),
        "d2": lambda p: figures.fig_d2(traj, d2, scenario, "d2", p),
        "criterion": lambda p: figures.fig_criterion(
            traj, {k: np.sum(t**2, axis=0) for k, t in tau.items()}, "criterion", p),
        "clearance": lambda p: figures.fig_clearance(
            traj, {k: walk() / n for k in names}, rng.choice([None, 0.05]), "clearance", p),
        "peaks": lambda p: figures.fig_peak_torques(
            {k: np.abs(t).max(axis=1) for k, t in tau.items()},
            np.array([rng.uniform(1, 50), np.inf, rng.uniform(1, 50)]), "peaks", p),
    }
    out = {}
    for key, draw in jobs.items():
        draw(path / f"{key}.png")
        with Image.open(path / f"{key}.png") as img:
            out[key] = np.asarray(img.convert("RGBA"))
    return out


@pytest.mark.parametrize("seed", [0, 1])
def test_a_kept_figure_gives_the_pixels_of_a_new_one(short_scenario, tmp_path, seed):
    """Every figure drawn again on the axes its layout kept (figures.layout), after one with
    other curves, limits, labels and legends, is pixel for pixel the figure drawn new."""
    traj = plan(short_scenario)
    figures.drop_kept()
    _figures(traj, short_scenario, np.random.default_rng(seed + 100),
             ("intuitive", "pointwise", "ocp"), tmp_path)
    kept = _figures(traj, short_scenario, np.random.default_rng(seed), ("pointwise", "ocp"),
                    tmp_path)
    figures.drop_kept()
    new = _figures(traj, short_scenario, np.random.default_rng(seed), ("pointwise", "ocp"),
                   tmp_path)
    for key in new:
        assert np.array_equal(kept[key], new[key]), key


def test_a_kept_figure_comes_back_empty():
    """figures.layout hands back its figure with no artist, legend, title or label, and with
    autoscaling on again where the last figure fixed its limits."""
    figures.drop_kept()
    fig, ax = figures.layout(("test",), lambda: pyplot().subplots(figsize=(3, 2)))
    ax.plot([0, 1], [2, 3], label="a")
    ax.axhline(1.0)
    ax.broken_barh([(0, 1)], (0, 1))
    ax.bar([0, 1], [1, 2])
    ax.text(0, 0, "t")
    ax.legend()
    ax.set(title="T", xlabel="x", ylabel="y", ylim=(0, 9))
    fig.suptitle("S")
    again, ax2 = figures.layout(("test",), lambda: pytest.fail("made a new figure"))
    assert again is fig and ax2 is ax
    assert not (ax.lines or ax.collections or ax.patches or ax.texts or ax.containers)
    assert ax.get_legend() is None and ax.get_autoscaley_on() and ax.get_autoscalex_on()
    assert (ax.get_title(), ax.get_xlabel(), ax.get_ylabel(), fig.get_suptitle()) == ("",) * 4
    figures.drop_kept()


def test_the_rating_line_is_in_the_legend_whichever_joint_is_rated(tmp_path, monkeypatch):
    """One legend entry for the ratings, whichever joints have one; none without ratings."""
    legends, real = [], figures._save

    def save(fig, path):
        legends.append(sorted(t.get_text() for t in fig.axes[0].get_legend().get_texts()))
        return real(fig, path)

    monkeypatch.setattr(figures, "_save", save)
    inf = np.inf
    for ratings in ([inf, 8.3, 1.0], [12.5, inf, inf], [inf, inf, 1.0], [inf, inf, inf]):
        figures.fig_peak_torques({"ocp": np.ones(3)}, np.array(ratings), "t",
                                 tmp_path / "p.png")
    assert legends == [["ocp", "rating"]] * 3 + [["ocp"]]
    figures.drop_kept()
