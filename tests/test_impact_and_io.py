"""Impact classification rules on synthetic signals; sweep results saved and loaded back."""
from __future__ import annotations

import json

import numpy as np
import pytest

import hypoid
from hypoid import ImpactType, classify

t = np.linspace(0, 2 * np.pi, 1000)


@pytest.mark.parametrize("signal, expected", [
    (3 + 0.5 * np.cos(t), "N1"), (0.5 * np.cos(t), "N2"), (-3 + 0.5 * np.cos(t), "N3"),
    (1.5 + 1.0 * np.cos(t), "S1"), (-1.5 + 1.0 * np.cos(t), "S2"), (3.0 * np.cos(t), "D"),
    (1.0 + 0 * t, "N1"),  # resting exactly on the drive flank is contact
])
def test_impact_classification_on_synthetic_signals(signal, expected):
    assert classify(signal).name == expected


def test_unknown_for_non_finite_signal():
    assert classify(np.array([1.0, np.nan])) is ImpactType.UNKNOWN


def test_impact_types_explain_themselves():
    assert "double-sided" in ImpactType.D.description and ImpactType.S1.family == "single-sided"
    assert ImpactType.N1.family == "no impact"


def test_kernel_classification_matches_the_recorded_signal():
    case = hypoid.LoadCase.from_table(2.01)
    for w, start in ((0.90, 0.85), (0.95, 0.85), (1.00, 0.85)):
        sim = hypoid.simulate(case, w, from_w=start, periods=2)
        assert classify(sim.p) is sim.impact


@pytest.fixture(scope="module")
def result():
    return hypoid.sweep(hypoid.LoadCase.from_table(2.01), hypoid.frequency_grid(0.8, 1.2, 0.02))


def test_dataset_layout_and_attrs(result):
    ds = result.to_dataset()
    assert ds.sizes == {"direction": 2, "frequency": 21, "sample": 32}
    assert list(ds["direction"].values) == ["up", "down"]
    assert ds.attrs["method"] == "rk4" and ds.attrs["tp"] == 2.01
    assert result.case.to_dict() == hypoid.LoadCase.from_table(2.01).to_dict()
    assert result.settings.steps_per_period == 256


@pytest.mark.parametrize("suffix", [".nc", ".json"])
def test_save_and_load_round_trip(result, tmp_path, suffix):
    path = tmp_path / f"sweep{suffix}"
    result.save(path)
    back = hypoid.SweepResult.load(path)
    for var in ("fd_std", "fd_mean", "impact", "period", "end_p"):
        np.testing.assert_array_equal(back.dataset[var].values, result.dataset[var].values)
    assert back.case.to_dict() == result.case.to_dict()


def test_json_of_hypoid_0_1_still_loads(result, tmp_path):
    """0.1 wrote one object per branch; files in that layout load into the same dataset."""
    ds = result.dataset.drop_dims("sample")  # 0.1 kept no stroboscopic samples
    old = {"attrs": dict(ds.attrs), "frequency": ds["frequency"].values.tolist(), "coords": {},
           "branches": {d: {k: ds[k].sel(direction=d).values.tolist() for k in ds.data_vars} for d in ("up", "down")}}
    (tmp_path / "old.json").write_text(json.dumps(old))
    back = hypoid.SweepResult.load(tmp_path / "old.json")
    for var in ds.data_vars:
        np.testing.assert_array_equal(back.dataset[var].values, ds[var].values)
    assert back.case.to_dict() == result.case.to_dict()


def test_csv_round_trip_and_column_order(result, tmp_path):
    path = tmp_path / "sweep.csv"
    result.save(path)
    header = path.read_text().splitlines()[0]
    assert header == "direction,frequency,fd_std,fd_mean,fd_min,fd_max,p_min,p_max,impact,period,motion,lyapunov"
    rows = path.read_text().splitlines()[1:]
    assert rows[0].startswith("up,0.8,") and rows[21].startswith("down,1.2,")  # sweep order
    back = hypoid.SweepResult.load(path)
    np.testing.assert_allclose(back.dataset["fd_std"].values, result.dataset["fd_std"].values, rtol=1e-9)
    np.testing.assert_array_equal(back.dataset["impact"].values, result.dataset["impact"].values)
