"""Studies side by side (railwear.plots.fig_compare_studies, `railwear plot --compare`)."""

import numpy as np
import pytest

from railwear.plots import fig_compare_studies, study_label
from railwear.study import read_results, run_study

#: a reduced chain (coarse grids, a fixed 0.3 s window)
FAST = dict(integrator={"rtol": 0.1, "atol": 0.02}, study={"distance": 20.0}, wheel={"resample": 1.0}, geometry={"n_y": 31, "n_yaw": 3, "grid": 0.2},
            dynamics={"averaging": "fixed", "t_transient": 0.3, "t_chunk": 0.15, "t_max": 0.3},
            contact={"nx": 8, "ny": 8}, output={"figures": False, "stage_figures": False})


@pytest.fixture(scope="module")
def two_studies(tmp_path_factory):
    paths = []
    for name, bound in (("elliptic", "elliptic"), ("parabolic", "parabolic")):
        cfg = {**FAST, "study": {**FAST["study"], "name": name}, "contact": {**FAST["contact"], "bound": bound}}
        out = tmp_path_factory.mktemp(name)
        paths.append(run_study(cfg, outdir=out, progress=False, device="cpu").path)
    return paths


def test_compare_figure_draws_each_study(two_studies):
    rs = [read_results(p) for p in two_studies]
    assert study_label(rs[0]) == "elliptic (hertz+fastsim)"
    fig = fig_compare_studies(rs)
    ax0, ax1 = fig.axes
    # the new profile and one worn profile per study; one wear-depth line per study
    assert len(ax0.lines) == 3 and len(ax1.lines) == 2
    for line, r in zip(ax1.lines, rs):
        assert np.allclose(line.get_ydata(), np.asarray(r["w"][-1]) * 1e3)
    with pytest.raises(ValueError, match="labels"):
        fig_compare_studies(rs, labels=["one"])


def test_plot_command_compare(two_studies, tmp_path):
    from railwear.cli import main

    assert main(["plot", str(two_studies[0]), "--no-stages", "--out", str(tmp_path),
                 "--compare", str(two_studies[1])]) == 0
    assert (tmp_path / "compare_studies.png").stat().st_size > 1000


def test_wheel_wear_map_shows_the_recorded_wear(two_studies):
    from railwear.plots import fig_wear_map

    r = read_results(two_studies[0])
    fig = fig_wear_map(r)
    mesh = fig.axes[0].collections[0]
    # one cell per recorded state and profile point, the colours the wear depth [mm]
    assert np.asarray(mesh.get_array()).size == r["w"].size
    assert np.nanmax(mesh.get_array()) == pytest.approx(np.max(r["w"]) * 1e3)
