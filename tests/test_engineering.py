"""Engineering front end: physical units, mesh tables on disk, spur preset, coast-side stiffness."""
from __future__ import annotations

import json
import math
import subprocess

import numpy as np
import pandas as pd
import pytest

import hypoid
from hypoid.model.errors import ValidationError
from hypoid.model.tables import MeshTable, default_table
from hypoid.model.units import PhysicalSystem
from reference import steady_reference


def test_hand_computed_conversion():
    s = PhysicalSystem(ip=1.0, ig=1.0, lambda_pm=1.0, lambda_gm=1.0, kmm=1.0, backlash=1.0, torque=2.0,
                       pinion_teeth=1)
    assert s.m_em == pytest.approx(0.5)
    assert s.omega_n == pytest.approx(math.sqrt(2))
    assert s.eta == pytest.approx(1.0)
    assert s.tp == pytest.approx(1.0)  # 1 * 2 / (1 * 2 * 1)
    assert s.fs_newton == pytest.approx(2.0)
    assert s.pinion_rpm(1.0) == pytest.approx(60 * math.sqrt(2) / (2 * math.pi))


def test_conversion_round_trip_on_the_table1_pair():
    s = PhysicalSystem.table1()
    assert s.eta == pytest.approx(0.74, abs=1e-4) and s.tp == pytest.approx(2.01, abs=1e-3)
    # the dimensionless mean force maps back to the physical one exactly
    assert s.force_newton((1 + s.eta) * s.tp) == pytest.approx(s.fs_newton, rel=1e-12)
    for w in (0.3, 1.0, 2.2):
        assert s.w_from_rpm(s.pinion_rpm(w)) == pytest.approx(w, rel=1e-12)
    assert s.displacement_um(1.0) == pytest.approx(50.0)


def test_convert_cli_prints_the_required_fields():
    p = subprocess.run(["hypoid", "convert", "--ip", "0.002", "--ig", "0.05", "--lambda-pm", "0.0391",
                        "--lambda-gm", "0.168175", "--kmm", "2e8", "--backlash", "50e-6", "--torque", "1367.6",
                        "--pinion-teeth", "10"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    assert out["eta"] == pytest.approx(0.74, abs=1e-4) and out["tp"] == pytest.approx(2.01, abs=1e-3)
    assert out["omega_n"] == pytest.approx(16309.9, rel=1e-4)
    assert out["fs_newton"] == pytest.approx(1367.6 / 0.0391)
    assert out["rpm_at_w1"] == pytest.approx(60 * 16309.9 / (2 * math.pi) / 10, rel=1e-4)


@pytest.mark.parametrize("suffix", [".csv", ".json"])
def test_table2_file_round_trip(tmp_path, suffix):
    path = tmp_path / f"t{suffix}"
    default_table().write(path)
    back = MeshTable.read(path)
    pd.testing.assert_frame_equal(back.frame, default_table().frame)
    for tp in (0.99, 1.5, 3.0):
        assert back.mesh_at(tp).to_dict() == default_table().mesh_at(tp).to_dict()


def test_contact_table_with_several_harmonics(tmp_path):
    path = tmp_path / "tca.csv"
    path.write_text("tp,eta,k_a1,k_phase1_pi,k_a2,k_phase2_pi,e_a1,e_phase1_pi\n"
                    "1.0,0.7,0.10,0.0,0.02,0.5,0.4,0.7\n2.0,0.7,0.06,0.1,0.01,0.4,0.4,0.7\n")
    mesh = MeshTable.read(path).mesh_at(1.5)
    assert len(mesh.k.amplitudes) == 2 and 0.01 < mesh.k.amplitudes[1] < 0.02
    assert mesh.lambda_p.amplitudes == [0.0]
    r = hypoid.sweep(hypoid.LoadCase(tp=1.5, mesh=mesh), [0.5, 1.0], direction="up")
    assert (r.dataset["status"] == 0).all()


@pytest.mark.parametrize("text, where", [
    ("tp,eta,k_a1,k_phase1_pi\n1,0.7,0.1,0\n2,0.7,abc,0\n", "row 2, column 'k_a1'"),
    ("tp,eta,k_a1,k_phase1_pi\n1,0.7,0.1,0\n2,0.7,-0.1,0\n", "row 2, column 'k_a1'"),
    ("tp,eta,k_a1,k_phase1_pi\n2,0.7,0.1,0\n1,0.7,0.1,0\n", "row 2, column 'tp'"),
    ("tp,eta,k_a1,k_phase1_pi\n1,0,0.1,0\n", "row 1, column 'eta'"),
    ("tp,eta,k_b1\n1,0.7,0.1\n", "column 'k_b1'"),
    ("tp,k_a1\n1,0.1\n", "column 'eta'"),
    ("tp,eta,k_a1,k_phase1\n1,0.7,0.1,0\n", "column 'k_phase1'"),
    ("tp,eta,k_a1,k_phase1_pi\n1,0.7,inf,0\n", "row 1, column 'k_a1'"),
])
def test_malformed_tables_name_row_and_column(tmp_path, text, where):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ValidationError) as err:
        MeshTable.read(path)
    assert where in str(err.value)


def test_spur_preset_resonance_near_one_with_jumps_at_light_mean_force():
    case = hypoid.LoadCase.spur_kahraman_singh(mean_force=0.1)
    assert case.damping == "viscous" and case.to_array()[hypoid.model.layout.DAMPING_MODEL] == 1.0
    r = hypoid.sweep(case, hypoid.frequency_grid(0.5, 1.5, 0.01))
    ds = r.dataset
    up = ds["fd_std"].sel(direction="up")
    w_peak = float(ds["frequency"][int(np.argmax(up.values))])
    assert 0.75 < w_peak < 1.05  # primary resonance, bent to lower frequency (softening)
    # a branch change: the response doubles between neighbouring frequencies (jump up, sweeping up)
    u = up.values
    steps = np.abs(np.diff(u)) / np.minimum(u[:-1], u[1:])
    assert steps.max() > 0.5 and float(ds["frequency"][int(np.argmax(steps)) + 1]) == w_peak
    # up and down differ over a band (hysteresis), and the damper keeps mean(L Fd) = Fs (L = 1)
    diff = np.abs(up.values - ds["fd_std"].sel(direction="down").values)
    assert (diff > 0.1 * up.values.max()).sum() >= 5
    assert float(abs(ds["lfd_mean"] - case.fs).max()) < 1e-7
    # in free flight the viscous model still carries the damper's force: Fd is not zero
    sim = hypoid.simulate(case, w_peak, x0=(r.point("up", w_peak)["end_p"], r.point("up", w_peak)["end_v"]))
    apart = np.abs(sim.p) < 1
    assert apart.any() and np.any(sim.fd[apart] != 0)


def test_coast_flank_stiffness_matches_an_independent_reference_and_acts_only_where_touched():
    """The default case is symmetric (coast_ratio 1).  A stiffer coast flank (ratio 2) must change
    only the responses that reach the coast flank (double-sided impacts, D, in either run); where it acts, the engine's steady Fd STD and mean must
    agree with the DOP853 reference (tests/reference.py, the equation re-typed with its own
    coast-side stiffness), and differ from the symmetric value by far more than that agreement."""
    case = hypoid.LoadCase.from_table(0.99)
    assert case.coast_ratio == 1.0
    w = hypoid.frequency_grid(0.8, 1.2, 0.02)
    a = hypoid.sweep(case, w)
    stiff = case.copy(coast_ratio=2.0)
    c = hypoid.sweep(stiff, w)
    fa, fc = a.dataset["fd_std"].values, c.dataset["fd_std"].values
    changed = np.abs(fc - fa) > 1e-6 * fa
    touches = (a.dataset["impact"].values == hypoid.ImpactType.D) | (c.dataset["impact"].values == hypoid.ImpactType.D)
    assert changed.any() and np.all(touches[changed])
    # one double-sided point of the stiff run, against the reference with the same coast stiffness
    d = np.argwhere((c.dataset["impact"].values == hypoid.ImpactType.D) & changed)
    assert d.size
    i, j = d[len(d) // 2]
    branch, wj = str(c.dataset["direction"].values[i]), float(w[j])
    pt = c.point(branch, wj)
    mean, std, _, _ = steady_reference(stiff, wj, (pt["end_p"], pt["end_v"]))
    assert abs(pt["fd_std"] - std) / std < 1e-5 and abs(pt["fd_mean"] - mean) / mean < 1e-5
    symmetric = a.point(branch, wj)["fd_std"]
    assert abs(symmetric - std) / std > 1e-3  # the reference tells the two flanks apart
