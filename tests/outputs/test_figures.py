"""write_png: the pixels matplotlib's own PNG writer gives, in a smaller, faster file."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from ocp.outputs.figures import DPI, pyplot, write_png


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
