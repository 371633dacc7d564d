import matplotlib.figure
import matplotlib.image
import numpy as np
import pytest

from mhi_mujoco.analysis.passivity import (
    COUPLED_BOUND,
    DEVICE_PASSIVITY,
    EXACT_BOUNDARY,
    ZwidthTheory,
)
from mhi_mujoco.studies.zwidth.analysis import (
    zwidth_boundary,
)
from mhi_mujoco.studies.zwidth.figure import zwidth_figure, zwidth_panels

K_KEY, B_KEY = "wall.stiffness_n_per_mm", "wall.damping_n_s_per_mm"
GRID = [2.0, 4.0, 8.0, 11.3, 16.0, 22.6, 32.0]  # N/mm


def _theory() -> ZwidthTheory:
    """wall_tap's device and firm grip: 0.06 N·s/m of its own, a hand of 10 N·s/m and
    300 N/m, 0.6 kg."""
    return ZwidthTheory(
        device_damping_n_s_per_m=0.06,
        hand_damping_n_s_per_m=10.0,
        hand_stiffness_n_per_m=300.0,
        mass_kg=0.6,
        coulomb_friction_n=0.0,
        delay_period_s=0.01,
    )


def _rows():
    """Synthetic votes: two estimators over four damping values, 6 seeds per point,
    drawn from logistics around 20 and 14 N/mm (seeded), one separated group."""
    rng = np.random.default_rng(7)
    table = {"estimator.name": [], B_KEY: [], K_KEY: [], "unstable": []}
    for name, centre in (("raw", 20.0), ("smoother", 14.0)):
        for damping in (0.0, 0.001, 0.002, 0.005):
            middle = centre * (1 + 100 * damping)
            for k in GRID:
                p = 1 / (1 + (middle / k) ** (8 if name == "raw" else 200))
                for vote in rng.random(6) < p:
                    for key, value in zip(table, (name, damping, k, bool(vote)), strict=True):
                        table[key].append(value)
    return zwidth_boundary(table, K_KEY, B_KEY, group_keys=("estimator.name",))


@pytest.fixture
def legend_texts(monkeypatch):
    """The legend entries of every figure saved while the test runs."""
    texts: list[str] = []
    save = matplotlib.figure.Figure.savefig

    def capture(fig, *args, **kwargs):
        for ax in fig.axes:
            legend = ax.get_legend()
            if legend is not None:
                texts.extend(t.get_text() for t in legend.get_texts())
        return save(fig, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", capture)
    return texts


def test_the_theory_has_the_three_named_curves():
    curves = _theory().curves(np.array([0.0, 1.0]))
    assert {
        "device passivity (Colgate–Schenkel, b = device)",
        "coupled stability bound (Colgate–Schenkel, b = device + hand)",
        "exact boundary (1-DoF, sampled-data eigenvalues)",
    } <= set(curves)
    assert tuple(curves)[:3] == (DEVICE_PASSIVITY, COUPLED_BOUND, EXACT_BOUNDARY)


@pytest.mark.slow
def test_the_figure_draws_the_curves_and_the_estimates(tmp_path, legend_texts):
    rows = _rows()
    fits = {r["fit"] for r in rows}
    assert "logistic" in fits and "separated" in fits  # both kinds of estimate are drawn
    path = tmp_path / "zwidth.png"
    zwidth_figure(rows, _theory(), path)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert path.stat().st_size > 30_000  # an empty 768 × 672 canvas is a few kB
    image = matplotlib.image.imread(path)
    # Non-trivial: many colours (curves, two estimators, bands, text), not one blank.
    assert len(np.unique(image.reshape(-1, image.shape[-1]), axis=0)) > 200
    for name in (DEVICE_PASSIVITY, COUPLED_BOUND, EXACT_BOUNDARY):
        assert any(text.startswith(name) for text in legend_texts), name
    assert "estimate (logistic 50 %) and 95 % interval" in legend_texts
    assert "votes separate: bracket, its geometric mean" in legend_texts
    assert {"raw", "smoother"} <= set(legend_texts)


@pytest.mark.slow
def test_the_figure_draws_old_rows_without_an_estimate(tmp_path, legend_texts):
    # Rows written before the fit (no boundary fields) still draw, as brackets only.
    rows = [
        {k: v for k, v in r.items() if not k.startswith("boundary") and k != "fit"} for r in _rows()
    ]
    path = tmp_path / "zwidth.png"
    zwidth_panels([("old rows", rows, _theory())], path)
    assert path.stat().st_size > 30_000
    assert not any(text.startswith("estimate") for text in legend_texts)
