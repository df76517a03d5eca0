"""The dashboard's upload of a mesh table (tooth contact analysis), issue #8: without a browser
(the FileInput's value set as the browser sets it) and once in Chromium."""
from __future__ import annotations

import numpy as np
import pytest

import hypoid
from hypoid.model.tables import MAX_TABLE_BYTES, MeshTable

from hypoid.components import compute
from hypoid.components.dashboard import Dashboard
from hypoid.components.parameters import MAX_UI_HARMONICS, SweepParameters

from helpers import tca_frame

TP = 2.01


@pytest.fixture
def dash(dashboard):
    return dashboard


def _written(tmp_path, frame, name="tca.csv") -> tuple[bytes, MeshTable]:
    """The bytes of ``frame`` written by MeshTable's writer, and the table those bytes hold."""
    path = tmp_path / name
    MeshTable(frame, source=name).write(path)
    data = path.read_bytes()
    return data, MeshTable.read(path)


def _upload(d, data: bytes, filename: str) -> None:
    """As the browser does: one change of the FileInput's value and filename."""
    d.controls.table.upload.param.update(value=data, filename=filename)


def _assert_plots(d, table, tp):
    ref = hypoid.sweep(hypoid.LoadCase.from_table(tp, zeta=d.params.zeta, table=table))
    for var in ("fd_std", "fd_mean"):
        pl = d.spectra.plotted(var)
        for b in ("up", "down"):
            np.testing.assert_allclose(pl["lines"][b]["value"], ref.branch(b)[var].values, rtol=1e-12)
        assert list(pl["markers"]["type"][pl["markers"]["branch"] == "up"]) == [t.name for t in ref.impacts("up")]
    assert d.spectra.plotted("fd_std")["fs"] == pytest.approx(ref.fs, rel=1e-12)


@pytest.mark.parametrize("name", ["tca.csv", "tca.json"])
def test_uploaded_table_is_what_the_dashboard_sweeps(dash, tmp_path, name):
    data, table = _written(tmp_path, tca_frame(), name)
    before = dash.spectra.plotted("fd_std")["markers"]["value"].copy()
    _upload(dash, data, name)
    assert dash.controls.table.error == "" and not dash.controls.table.alert.visible
    assert dash.params.table == table and dash.runner.run.key[7] == table
    assert dash.params.tp == TP  # inside the new table's range: the load is kept
    assert len(dash.params.k_a) == 2 and len(dash.controls.harmonics["k"]._sliders) == 2
    assert dash.runner.run.result.case.mesh.eta == pytest.approx(0.80)  # eta from the table
    _assert_plots(dash, table, TP)
    assert not np.allclose(before, dash.spectra.plotted("fd_std")["markers"]["value"])
    # between rows: the table's interpolation, not Table 2's
    dash.params.tp = 1.7
    _assert_plots(dash, table, 1.7)
    assert "tca" in dash.controls.table.status.object and table.digest[:12] in dash.controls.table.status.object
    assert not dash.controls.table.default.disabled


def test_malformed_csv_names_row_and_column_and_keeps_table_and_result(dash, tmp_path):
    data, table = _written(tmp_path, tca_frame())
    _upload(dash, data, "tca.csv")
    run, plotted = dash.runner.run, dash.spectra.plotted("fd_std")["markers"]["value"].copy()
    lines = data.decode().splitlines()
    cells = lines[3].split(",")
    col = lines[0].split(",").index("k_a1")
    cells[col] = "0.1x"
    bad = "\n".join(lines[:3] + [",".join(cells)] + lines[4:]).encode()
    first_input = dash.controls.table.upload
    _upload(dash, bad, "broken.csv")
    msg = dash.controls.table.error
    assert "broken.csv" in msg and "row 3, column 'k_a1'" in msg and "'0.1x'" in msg
    assert "Traceback" not in msg and dash.controls.table.alert.visible
    assert dash.params.table == table and dash.runner.run is run
    np.testing.assert_array_equal(dash.spectra.plotted("fd_std")["markers"]["value"], plotted)
    # a fresh input, so the corrected file can be chosen again (the browser fires no change for
    # the same file); a good upload clears the message
    assert dash.controls.table.upload is not first_input and dash.controls.table.upload.value is None
    assert list(dash.controls.table._slot) == [dash.controls.table.upload]
    _upload(dash, hypoid.default_table().to_bytes("t2.csv"), "t2.csv")
    assert dash.controls.table.error == "" and dash.params.table == hypoid.default_table()


@pytest.mark.parametrize("content, filename, needle", [
    (b"tp,eta,k_a1\n" + b"1.0,0.7,0.1\n" * 100_000, "huge.csv", f"at most {MAX_TABLE_BYTES} bytes"),
    (b"\xff\xfe\x00t", "utf16.csv", "not UTF-8"),
    (b"[1, 2]", "rows.json", "list of row objects"),
    (b'[{"tp": 1, "eta": 0.7}, {"tp": 2}]', "gap.json", "row 2, column 'eta': missing value"),
    (b"tp,eta,k_a1\n1,0.7,0.1\n", "one.csv", "at least two loads"),
    (b"tp,eta,k_a1\n1,0.7,0.1\n2,0.7,1.5\n", "stiff.csv", "row 2, column 'k_a1': 1.5 is outside"),
    (b"tp,eta,k_a1,k_a2\n1,0.7,0.5,0.6\n2,0.7,0.1,0\n", "soft.csv", "row 1, column 'k_a*': amplitudes sum to 1.1"),
    ("tp,eta," + ",".join(f"e_a{n}" for n in range(1, MAX_UI_HARMONICS + 2)) + "\n"
     + "1,0.7" + ",0.01" * (MAX_UI_HARMONICS + 1) + "\n2,0.7" + ",0.01" * (MAX_UI_HARMONICS + 1) + "\n",
     "many.csv", f"column 'e_a{MAX_UI_HARMONICS + 1}'"),
])
def test_refused_uploads_change_nothing(dash, content, filename, needle):
    run, key = dash.runner.run, dash.params.key()
    _upload(dash, content if isinstance(content, bytes) else content.encode(), filename)
    assert needle in dash.controls.table.error and filename in dash.controls.table.error
    assert dash.params.key() == key and dash.runner.run is run
    assert dash.params.param.tp.bounds == (0.99, 3.27)


def test_cache_distinguishes_tables(dash, tmp_path):
    # two tables with the same harmonics at Tp 2.01, differing only in eta: without the table in
    # the key the second would reuse the first's sweep
    data_a, a = _written(tmp_path, tca_frame(eta=0.80), "a.csv")
    data_b, b = _written(tmp_path, tca_frame(eta=0.60), "b.csv")
    _upload(dash, data_a, "a.csv")
    key_a, res_a = dash.params.key(), dash.runner.run.result
    _upload(dash, data_b, "b.csv")
    key_b, res_b = dash.params.key(), dash.runner.run.result
    assert key_a[:7] == key_b[:7] and key_a != key_b
    assert res_a.fs == pytest.approx(1.80 * TP) and res_b.fs == pytest.approx(1.60 * TP)
    assert not np.allclose(res_a.branch("up")["fd_std"].values, res_b.branch("up")["fd_std"].values)
    # the same content under another name and format is the same table: one cached sweep
    _upload(dash, a.to_bytes("again.json"), "again.json")
    assert dash.params.table.source == "again.json" and dash.runner.run.result is res_a
    runner = compute.SweepRunner()  # another session, another table object of b's content
    runner.request(SweepParameters(table=MeshTable.from_bytes(data_b, "b-copy.csv"), tp=TP).key(), threaded=False)
    assert runner.run.result is res_b
    # a per-session table: another dashboard opens on Table 2
    assert Dashboard(sync_url=False).params.table == hypoid.default_table()


def test_load_range_and_presets_follow_the_table_and_use_table2_resets(dash, tmp_path):
    f = tca_frame()
    f["tp"] = [1.2, 2.4, 3.6, 4.8, 6.0]
    data, table = _written(tmp_path, f, "wide.csv")
    _upload(dash, data, "wide.csv")
    c = dash.controls
    assert dash.params.param.tp.bounds == (1.2, 6.0) and (c.tp.start, c.tp.end) == (1.2, 6.0)
    assert SweepParameters.param.tp.bounds == (0.99, 3.27)  # other sessions keep Table 2's range
    assert c.preset.options == ["1.2", "2.4", "3.6", "4.8", "6"] and c.preset.value is None
    c.preset.value = "4.8"
    assert dash.params.tp == 4.8 and dash.runner.run.key[0] == 4.8
    assert dash.params.k_a == pytest.approx([0.0462 * 1.5, 0.008])  # the 4th row's harmonics
    _assert_plots(dash, table, 4.8)
    report = dash.downloads._report().getvalue().decode()
    assert table.describe() in report  # the export names the table (name, loads, sha256)
    c.table.default.clicks += 1  # "Use Table 2"
    assert dash.params.table == hypoid.default_table() and c.table.default.disabled
    assert dash.params.tp == 3.27 and (c.tp.start, c.tp.end) == (0.99, 3.27)  # 4.8 clamped
    assert dash.params.k_a == [0.0458] and c.preset.value == "3.27"
    _assert_plots(dash, hypoid.default_table(), 3.27)


# -- in Chromium ----------------------------------------------------------------------------------
@pytest.mark.ui
def test_browser_upload_changes_the_spectra(tmp_path):
    pytest.importorskip("playwright")
    from dashboard_browser import (browser_page, chromium_path, served_dashboard, spectrum_data, wait_for_spectra,
                                   wait_until as wait)

    if chromium_path() is None:
        pytest.skip("needs Debian's chromium (apt-get install chromium)")
    f = tca_frame()
    f["tp"] = [1.2, 2.4, 3.6, 4.8, 6.0]  # a range beyond Table 2's: the URL must still follow
    path = tmp_path / "tca.csv"
    MeshTable(f, source="tca.csv").write(path)
    table = MeshTable.read(path)

    with served_dashboard() as (url, sessions), browser_page() as page:
        page.goto(url)
        before = wait_for_spectra(page)["fd_std"]["value"]
        d = sessions[-1]
        page.locator(".table-upload input[type=file]").set_input_files(str(path))
        wait(lambda: d.runner.run.key[7] == table and not d.runner.busy, "the run on the uploaded table")
        expected = d.runner.run.result
        assert expected.case.mesh.k.nharm == 2

        def shown_is_expected():
            s = spectrum_data(page, "fd_std")
            b = np.array(s["branch"])
            up = np.array(s["value"])[b == "up"]
            return up.size == expected.frequency.size and np.allclose(up, expected.branch("up")["fd_std"].values,
                                                                      equal_nan=True)

        wait(shown_is_expected, "the new spectra in the page")
        assert not np.allclose(before, spectrum_data(page, "fd_std")["value"])
        status = wait(lambda: (t := page.locator(".table-status p").first.inner_text()) and "tca.csv" in t and t,
                      "the table's name in the sidebar")
        assert table.digest[:12] in status
        page.locator(".bk-btn:has-text('4.8')").first.click()  # a load only this table has
        wait(lambda: d.runner.run.key[0] == 4.8 and not d.runner.busy, "the run at Tp 4.8")
        wait(lambda: (s := spectrum_data(page, "fd_std")) and np.allclose(
            np.array(s["value"])[np.array(s["branch"]) == "up"], d.runner.run.result.branch("up")["fd_std"].values,
            equal_nan=True), "the spectra at Tp 4.8")
        assert page.errors == []
        # the link of this view carries tp = 4.8 but not the table: a new session opens on Table 2
        # and says what it did not apply, instead of breaking
        page.goto(url + "?tp=4.8")
        wait_for_spectra(page)
        d2 = sessions[-1]
        assert d2 is not d and d2.params.table == hypoid.default_table() and d2.params.tp == TP
        warning = page.locator(".alert-warning p").first.inner_text()
        assert "not applied" in warning and "tp=4.8" in warning and "Traceback" not in warning
        assert page.errors == []
