"""study.h5: the EN 15313 wheel measures of every recorded state, and labelled axes.

A reduced default study (S1002 / UIC60 1:40, one Heun step of 20 km, coarse
tables, the reduced tables of ``tests/test_default_study.py``) records the
wheel measures of each state's worn profile (``history/info/flange_thickness``
etc.; :func:`railwear.profiles.wheel_measures` against the new profile), and
every axis of its datasets is an HDF5 dimension scale, so that xarray reads
the groups with coordinates (``distance``, ``s``, ``step``, ``evaluation``).
"""

from __future__ import annotations

import warnings

import h5py
import numpy as np
import pytest

from railwear.errors import ProfileError
from railwear.profiles import WheelMeasures, wheel_measures
from railwear.study import build_operator, load_config, read_results, run_study, write_results
from railwear.study.results import History

#: the reduced tables of tests/test_default_study.py (default: 81 lateral shifts, 0.1 mm grid, 0.5 mm wear grid)
REDUCED = {"wheel": {"resample": 1.0}, "geometry": {"n_y": 41, "grid": 0.2}, "contact": {"nx": 8, "ny": 8}}
MEASURES = tuple(k for k, _ in WheelMeasures.NAMES)


def _config():
    cfg = load_config(None)
    return cfg.replace(dynamics={**cfg["dynamics"], "tol": 0.05, "t_chunk": 0.25}, **REDUCED).replace(
        study={"distance": 20.0}, integrator={"method": "heun", "step": 20.0, "max_depth_per_step": 1.0})


def _operator(cfg):
    op = build_operator(cfg, device="cpu")
    op.uniqueness_states = np.array([[8e-3, 0.0, 0.0, 0.0]])  # one other state keeps the check short
    return op


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """(result path, operator) of the reduced default study (about 1.5 s)."""
    cfg = _config()
    op = _operator(cfg)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the short window's convergence notes (tests/test_default_study.py)
        res = run_study(cfg, outdir=tmp_path_factory.mktemp("labels"), progress=False, operator=op)
    return res.path, op


# ---------------------------------------------------------------- wheel measures

def test_every_recorded_state_has_the_wheel_measures_of_its_worn_profile(study):
    """The first state's measures are those of the new profile: S1002 "h28 e32.5" (EN 13715's
    designation: S_h = 28 mm, S_d = 32.5 mm; the study's wheel is the standard's curve resampled
    at 1 mm, so within 0.01 mm), no hollow wear and no diameter loss. The last state's are
    those of ``wheel.offset(w)`` of its recorded w (not of a Heun stage at the same distance,
    whose w differs), and the flange, worn by flange hunting, has thinned: S_d decreases."""
    path, op = study
    r = read_results(path)
    info = r["info"]
    n = r["distance"].size
    assert n == 2
    for k in MEASURES:
        assert info[k].shape == (n,) and np.all(np.isfinite(info[k])), k
    new = wheel_measures(op.wheel, op.wheel)
    zero = wheel_measures(op.worn_profile(np.zeros(op.s.size)), op.wheel)
    # the operator measures the worn profile wheel.offset(w): at w = 0 a cubic spline through the new
    # wheel's points (1 mm apart), which departs from the standard's curve by O(dkappa h^2 / 400) at its
    # curvature jumps (dkappa ~ 1/13 mm: about 0.2 um); 1 um is a seventh of this run's S_d wear
    for k in MEASURES:
        assert info[k][0] == pytest.approx(getattr(zero, k), abs=1e-12), k
        assert info[k][0] == pytest.approx(getattr(new, k), abs=1e-6), k
    assert info["flange_thickness"][0] == pytest.approx(32.5e-3, abs=1e-5)
    assert info["flange_height"][0] == pytest.approx(28.0e-3, abs=1e-5)
    last = wheel_measures(op.worn_profile(r["w"][-1]), op.wheel)
    for k in MEASURES:
        assert info[k][-1] == pytest.approx(getattr(last, k), abs=1e-12), k
    assert np.max(r["w"][-1]) > 0
    assert np.all(np.diff(info["flange_thickness"]) <= 0.0)  # flange wear thins the flange
    assert info["flange_thickness"][-1] < info["flange_thickness"][0]
    assert info["diameter_loss"][-1] >= 0.0  # wear removes material at the tape circle
    with h5py.File(path, "r") as f:
        for k in MEASURES:
            ds = f[f"history/info/{k}"]
            assert ds.attrs["units"] == "m" and ds.attrs["description"] != "operator diagnostic", k


def test_a_profile_the_gauges_cannot_measure_does_not_stop_the_study(tmp_path, monkeypatch):
    """Where wheel_measures fails (a profile without a flange left), the state records NaN and the
    result's messages say why; the study runs to its end."""
    import railwear.evolution.wear_operator as ops

    def no_flange(profile, reference=None, **kw):
        raise ProfileError("wheel_measures: the flange tip does not reach the measuring height")

    monkeypatch.setattr(ops, "wheel_measures", no_flange)
    cfg = _config()
    op = _operator(cfg)
    op.uniqueness_at = ()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = run_study(cfg, outdir=tmp_path, progress=False, operator=op)
    r = read_results(res.path)
    assert r["complete"] and r["distance"].tolist() == [0.0, 20e3]
    for k in MEASURES:
        assert np.all(np.isnan(r["info"][k])), k
    assert np.all(np.isfinite(r["info"]["conicity"]))  # the other diagnostics are kept
    said = [m for m in r["messages"] if "measures_error" in m and "flange tip" in m]
    assert len(said) == 2  # one per recorded state


def test_the_wheel_measures_figure(study, tmp_path):
    """wheel_measures.png: S_d, S_h, q_R and the diameter loss [mm] over distance [km], drawn by the
    study figures and by `railwear plot`; a synthetic study (no profile) has none."""
    from railwear import plots
    from railwear.cli.plot import draw_study

    path, _ = study
    r = read_results(path)
    figs = plots.study_figures(r)
    fig = figs["wheel_measures.png"]
    lines = {ln.get_gid(): ln for ax in fig.axes for ln in ax.lines}
    assert set(lines) == {"flange_thickness", "flange_height", "flange_slope", "diameter_loss"}
    np.testing.assert_allclose(lines["flange_thickness"].get_ydata(), r["info"]["flange_thickness"] * 1e3)
    np.testing.assert_allclose(lines["diameter_loss"].get_xdata(), r["distance"] / 1e3)
    made = draw_study(path, tmp_path, stages=False)
    assert tmp_path / "wheel_measures.png" in made and (tmp_path / "wheel_measures.png").stat().st_size > 5000
    synthetic = {**r, "info": {k: v for k, v in r["info"].items() if k not in MEASURES}}
    assert "wheel_measures.png" not in plots.study_figures(synthetic)


# ---------------------------------------------------------------- labelled axes

def _scales(ds):
    return tuple(d[0].name if len(d) else None for d in ds.dims)


def test_every_axis_outside_the_state_is_a_dimension_scale(study):
    """h5py alone: history/* run along history/distance and history/s (= reference/s), the
    diagnostics' other axes along contact_y, wheel, member, run; steps/* along steps/step,
    evaluations/* along evaluations/evaluation; no dataset outside /state mixes labelled and
    unlabelled axes (netCDF-4 readers refuse that)."""
    path, _ = study
    r = read_results(path)
    with h5py.File(path, "r") as f:
        np.testing.assert_array_equal(f["history/s"][()], r["s"])
        np.testing.assert_array_equal(f["s"][()], r["s"])
        assert _scales(f["history/w"]) == ("/history/distance", "/history/s")
        assert _scales(f["history/power"]) == ("/history/distance", "/history/s")
        assert _scales(f["history/info/contact_s"]) == ("/history/distance", "/history/contact_y", "/wheel")
        assert _scales(f["history/info/member_amplitude"]) == ("/history/distance", "/member")
        assert _scales(f["history/info/uniqueness_initial_state"]) == ("/history/distance", "/run",
                                                                        "/state_component")
        assert _scales(f["checks/uniqueness/line_power"]) == ("/checks/uniqueness/distance", "/run")
        assert _scales(f["steps/h"]) == ("/steps/step",)
        assert _scales(f["evaluations/line_power"]) == ("/evaluations/evaluation",)
        assert _scales(f["reference/wheel_y"]) == ("/reference/s",) and _scales(f["energy"]) == ("/s",)
        np.testing.assert_array_equal(f["steps/step"][()], np.arange(r["steps"]["h"].size))
        np.testing.assert_array_equal(f["evaluations/evaluation"][()], np.arange(r["evaluations"]["role"].size))
        assert f["history/s"].attrs["units"] == "m" and f["steps/step"].attrs["units"] == "1"
        unlabelled = []

        def visit(name, obj):
            if isinstance(obj, h5py.Dataset) and obj.ndim and not name.startswith("state/"):
                if not (obj.is_scale or all(len(d) for d in obj.dims)):
                    unlabelled.append(name)

        f.visititems(visit)
        assert not unlabelled
    # the index coordinates are not rows of read_results' dicts
    assert "step" not in r["steps"] and "evaluation" not in r["evaluations"]


def test_xarray_opens_the_groups_with_coordinates(study):
    """xarray (h5netcdf engine) opens history with the coordinates distance and s equal to
    read_results' (and the wear w on them), history/info with named dimensions, steps and
    evaluations with their row index; no axis is phony."""
    xr = pytest.importorskip("xarray", reason="xarray is not installed (pip install -e '.[test]')")
    pytest.importorskip("h5netcdf", reason="h5netcdf is not installed (pip install -e '.[test]')")
    path, _ = study
    r = read_results(path)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with xr.open_dataset(path, group="history", engine="h5netcdf") as h:
            assert {"distance", "s"} <= set(h.coords)
            np.testing.assert_array_equal(h["distance"].values, r["distance"])
            np.testing.assert_array_equal(h["s"].values, r["s"])
            assert h["w"].dims == ("distance", "s")
            np.testing.assert_array_equal(h["w"].values, r["w"])
            assert h["s"].attrs["units"] == "m"
        with xr.open_dataset(path, group="history/info", engine="h5netcdf") as i:
            assert i["flange_thickness"].dims == ("distance",)
            np.testing.assert_array_equal(i["flange_thickness"].values, r["info"]["flange_thickness"])
            assert i["contact_s"].dims == ("distance", "contact_y", "wheel")
        with xr.open_dataset(path, group="steps", engine="h5netcdf") as st:
            assert st["h"].dims == ("step",) and "step" in st.coords
        with xr.open_dataset(path, group="evaluations", engine="h5netcdf") as ev:
            assert ev["role"].dims == ("evaluation",)
            np.testing.assert_array_equal(ev["distance"].values, r["evaluations"]["distance"])
        with xr.open_dataset(path, engine="h5netcdf") as root:
            assert root["energy"].dims == ("s",)
    assert not [w for w in caught if "phony" in str(w.message)]


def test_labelled_files_are_written_deterministically(tmp_path):
    """The same history gives the same bytes (the scales' references included), and a file with
    the scales passes its checksum when read back."""
    hist = History(s=np.linspace(0.0, 0.1, 11), circumference=2.9, V=40.0)
    hist.contact_y = np.linspace(-0.008, 0.008, 5)
    hist.distance, hist.w, hist.power, hist.n_evals = [0.0, 10.0], [np.zeros(11), np.full(11, 1e-6)], \
        [np.ones(11), np.ones(11)], [1, 3]
    hist.info = [{"contact_s": np.zeros((5, 2)), "conicity": np.array(0.2)},
                 {"contact_s": np.ones((5, 2)), "conicity": np.array(0.21), "extra": np.zeros(3)}]
    hist.h, hist.err, hist.rejected, hist.step_distance = [10.0], [0.5], [0], [10.0]
    cfg = load_config(None)
    a, b = tmp_path / "a.h5", tmp_path / "b.h5"
    write_results(a, hist, cfg, complete=True)
    write_results(b, hist, cfg, complete=True)
    assert a.read_bytes() == b.read_bytes()
    r = read_results(a)
    assert r["info"]["extra"].shape == (2, 3) and np.isnan(r["info"]["extra"][0]).all()
    with h5py.File(a, "r") as f:  # an axis no rule names gets an index coordinate of its own
        assert _scales(f["history/info/extra"]) == ("/history/distance", "/history_info_extra_dim1")


# ---------------------------------------------------------------- StudyResults

#: the keys of the dict read_results returned before StudyResults (its mapping face keeps them)
OLD_KEYS = {"s", "distance", "w", "power", "n_evals", "info", "contact_y", "steps", "energy", "evaluations", "checks",
            "messages", "reference", "config", "config_toml", "version", "complete", "attrs", "state"}


def test_study_results_attributes_are_the_stored_arrays(study):
    """Each attribute of read_results' StudyResults is the dataset of the file it documents (h5py
    alone, bit for bit), the config is the stored one, and the mapping of the old keys gives the
    same objects."""
    import dataclasses
    import json

    from railwear.study import StudyResults

    path, op = study
    r = read_results(path)
    assert isinstance(r, StudyResults) and r.path == path
    with h5py.File(path, "r") as f:
        for attr, ds in (("s", "reference/s"), ("distance", "history/distance"), ("w", "history/w"),
                         ("power", "history/power"), ("n_evals", "history/n_evals"), ("energy", "energy"),
                         ("contact_y", "history/contact_y")):
            np.testing.assert_array_equal(getattr(r, attr), f[ds][()], err_msg=attr)
        for group, d in (("steps", r.steps), ("evaluations", r.evaluations), ("history/info", r.info),
                         ("reference", r.reference), ("checks/uniqueness", r.checks["uniqueness"])):
            names = {k for k, v in f[group].items() if isinstance(v, h5py.Dataset)} - {"step", "evaluation"}
            assert set(d) == names, group
            for k in names:
                np.testing.assert_array_equal(d[k], f[f"{group}/{k}"][()], err_msg=f"{group}/{k}")
        assert r.config == json.loads(f.attrs["config_json"]) and r.config_toml == f.attrs["config_toml"]
        assert r.speed == f.attrs["speed_m_s"] and r.circumference == f.attrs["circumference_m"]
        assert r.summary["distance_m"] == f.attrs["summary_distance_m"] == r.distance[-1]
    assert r.speed == pytest.approx(_config().si("study", "speed"), rel=1e-15)
    assert r.complete and r.wear_depth is r.w and r.config_digest == _config().digest
    assert set(r.measures) == set(MEASURES) and all(r.measures[k] is r.info[k] for k in MEASURES)
    wheel, rail = r.profiles()
    np.testing.assert_array_equal(wheel.y, r.reference["wheel_y"])
    np.testing.assert_array_equal(rail.z, r.reference["rail_z"])
    np.testing.assert_array_equal(r.worn_wheel().z, wheel.offset(r.w[-1]).z)
    with pytest.raises(IndexError, match="^i: "):
        r.worn_wheel(r.distance.size)
    # the old dict's face
    assert set(r) == OLD_KEYS and len(r) == len(OLD_KEYS)
    assert all(r[k] is getattr(r, k) for k in OLD_KEYS)
    assert r.get("nothing") is None and {**r}["w"] is r.w
    with pytest.raises(KeyError):
        r["path"]  # an attribute, not one of the old keys
    # a checkpoint whose last steps are in its journal is not the HDF5 file xarray would read
    from railwear.errors import CheckpointError

    with pytest.raises(CheckpointError, match="journal"):
        dataclasses.replace(r, attrs={**r.attrs, "journal_records": 2}).dataset()


def test_study_results_open_the_groups_with_xarray(study):
    """StudyResults.dataset(group) and to_xarray() (h5netcdf): the history on the coordinates
    distance [m] and s [m] equal to the attributes, the root's energy on s, the steps on step."""
    pytest.importorskip("xarray", reason="xarray is not installed (pip install -e '.[test]')")
    pytest.importorskip("h5netcdf", reason="h5netcdf is not installed (pip install -e '.[test]')")
    path, _ = study
    r = read_results(path)
    with r.dataset("history") as h:
        np.testing.assert_array_equal(h["distance"].values, r.distance)
        np.testing.assert_array_equal(h["s"].values, r.s)
        assert h["w"].dims == ("distance", "s") and h["distance"].attrs["units"] == "m"
        np.testing.assert_array_equal(h["w"].values, r.w)
        np.testing.assert_array_equal(h["w"].sel(distance=r.distance[-1]).values, r.w[-1])
    with r.dataset(None) as root:
        assert root["energy"].dims == ("s",)
        np.testing.assert_array_equal(root["energy"].values, r.energy)
    with r.dataset("history/info") as info:
        np.testing.assert_array_equal(info["flange_thickness"].values, r.measures["flange_thickness"])
    tree = r.to_xarray()
    try:
        np.testing.assert_array_equal(tree["history"]["w"].values, r.w)
        np.testing.assert_array_equal(tree["steps"]["h"].values, r.steps["h"])
        assert tree["steps"]["h"].dims == ("step",)
    finally:
        tree.close()
