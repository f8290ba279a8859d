"""The Python package against the command line: same links bytes, same tracked numbers,
same messages, and C3D reading."""

import json
import math
import re
import shutil
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import polars as pl
import pytest

import exocal
from conftest import DEVICE, LAB_DEVICE, ROOT, run_exocal, to_counts

FLAT, MCP = "S1/exo/flat.csv", "S1/exo/mcp_flexion.csv"


@pytest.fixture(scope="module")
def device():
    return exocal.Device.load(DEVICE)


@pytest.fixture(scope="module")
def cli_links(sim):
    """`exocal calibrate` on S1's recordings (paths relative to the dataset)."""
    run_exocal("--quiet", "calibrate", "--device", DEVICE, "--flat", FLAT, "--mcp", MCP, "--hand-length-cm", "18.5",
               "--out", "links-cli.json", cwd=sim)
    return (sim / "links-cli.json").read_text()


def test_device_load_names_digits_and_columns(device):
    assert device.name == "maestro-twin"
    assert device.digits == ["index", "middle", "thumb"]
    assert device.sensor_columns("index")[0].startswith("index_")
    with pytest.raises(ValueError, match="digit 'pinky'"):
        device.sensor_columns("pinky")


def test_calibrate_from_paths_is_the_cli_links_file_byte_for_byte(sim, device, cli_links, monkeypatch):
    monkeypatch.chdir(sim)
    links = exocal.calibrate(device, FLAT, MCP, hand_length_cm=18.5)
    assert links.to_json() == cli_links
    back = exocal.Links.from_json(links.to_json(), device)
    assert back.to_json() == cli_links
    links.save("links-py.json")
    assert (sim / "links-py.json").read_text() == cli_links
    assert set(links.links) == {"index", "middle", "thumb"}
    assert len(links.links["thumb"]) == 8 and len(links.standard_errors["index"]) == 6
    assert links.provenance["tool"]["name"] == "exocal"
    assert links.provenance["flat_recording"] == FLAT
    assert links.diagnostics["index"]["iterations"] >= 1
    assert links.checks_failed == []


def test_calibrate_from_dataframes_and_dicts_gives_the_same_links(sim, device, cli_links):
    want = json.loads(cli_links)["digits"]
    flat = pd.read_csv(sim / FLAT, float_precision="round_trip")
    mcp = pd.read_csv(sim / MCP, float_precision="round_trip")
    for f, m in [
        (flat, mcp),
        (pl.from_pandas(flat), pl.from_pandas(mcp)),
        ({c: flat[c].to_numpy() for c in flat.columns}, {c: mcp[c].to_numpy() for c in mcp.columns}),
    ]:
        links = exocal.calibrate(device, f, m, hand_length_cm=18.5)
        for d, dl in want.items():
            assert links.links[d] == dl["links_mm"], (type(f), d)
        assert links.provenance["flat_recording"] == "<flat>"


def test_calibrate_weights_as_a_file_and_as_a_dict(sim, device, tmp_path, monkeypatch):
    w = {"index": [1, 2, 1, 1, 1, 1]}
    (tmp_path / "w.json").write_text(json.dumps(w))
    monkeypatch.chdir(sim)
    a = exocal.calibrate(device, FLAT, MCP, weights=tmp_path / "w.json", hand_length_cm=18.5)
    b = exocal.calibrate(device, FLAT, MCP, weights=w, hand_length_cm=18.5)
    assert a.links == b.links
    assert a.diagnostics["index"]["weights"] == [1, 2, 1, 1, 1, 1]
    assert b.provenance["weights_file"] == "<weights dict>" and len(b.provenance["weights_sha256"]) == 64
    with pytest.raises(ValueError, match="weight"):
        exocal.calibrate(device, FLAT, MCP, weights={"index": [1, 2]})


def test_track_is_exocal_track_to_1e_12(sim, device, cli_links, tmp_path):
    links = exocal.Links.from_json(cli_links, device)
    rec = sim / "S1/exo/index_mcp_pip_r1.csv"
    (tmp_path / "links.json").write_text(cli_links)
    run_exocal("--quiet", "track", "--device", DEVICE, "--links", tmp_path / "links.json", "-i", rec, "-o", tmp_path / "out.csv")
    cli = pd.read_csv(tmp_path / "out.csv", float_precision="round_trip")
    df = pd.read_csv(rec, float_precision="round_trip")
    for sensors in [rec, df, pl.from_pandas(df), {c: df[c].to_numpy() for c in df.columns}]:
        got = exocal.track(links, sensors)
        assert list(got) == list(cli.columns)
        for c in cli.columns:
            assert got[c].dtype == np.float64 and len(got[c]) == len(cli)
            np.testing.assert_allclose(got[c], cli[c].to_numpy(), rtol=0, atol=1e-12, err_msg=c)
    assert len(cli) > 100


def test_bad_input_raises_with_the_cli_messages(sim, device, tmp_path):
    with pytest.raises(OSError, match="no-such.csv"):
        exocal.calibrate(device, tmp_path / "no-such.csv", sim / MCP)
    df = pd.read_csv(sim / FLAT)
    df.iloc[2, 1] = np.nan
    with pytest.raises(ValueError, match=r"<flat>: row 3, column 2 '.*': expected a finite number"):
        exocal.calibrate(device, df, sim / MCP)
    bad_time = {"time_s": np.array([0.0, 0.0]), **{c: np.zeros(2) for c in device.sensor_columns("index")}}
    with pytest.raises(ValueError, match="row 2, column 1 'time_s': time must increase strictly"):
        exocal.track(exocal.Links.nominal(device), bad_time)
    with pytest.raises(ValueError, match="missing column 'index_"):
        exocal.track(exocal.Links.nominal(device), {"time_s": np.arange(3.0), "index_alpha2": np.zeros(3)})
    with pytest.raises(ValueError, match="the links file has digit 'middle' but the recording has no 'middle_\\*' columns"):
        exocal.track(exocal.Links.nominal(device), {"time_s": np.arange(3.0), **{c: np.zeros(3) for c in device.sensor_columns("index")}})
    with pytest.raises(ValueError, match="device: the links are for device 'other'"):
        exocal.Links.from_json(json.dumps({"device": "other", "digits": {"index": {"links_mm": [0] * 6, "segments_mm": [1, 1, 1]}}}), device)
    with pytest.raises(ValueError, match="--hand-length-cm must be a positive number"):
        exocal.calibrate(device, sim / FLAT, sim / MCP, hand_length_cm=-1.0)
    with pytest.raises(TypeError, match="expected a path"):
        exocal.track(exocal.Links.nominal(device), 42)


def test_read_c3d_points_gaps_and_analog_match_exocal_export(tmp_path):
    path = ROOT / "tests/data/c3d/ist_motionmonitor_GaitWithEMG.c3d"
    c = exocal.read_c3d(path)
    frames, markers = c.points.shape[:2]
    assert c.points.shape == (frames, len(c.labels), 3) and frames > 10
    assert c.analog.shape[0] == len(c.analog_labels) > 0 and c.analog_rate_hz > 0 and c.point_rate_hz > 0
    run_exocal("--quiet", "export", path, "--out", tmp_path / "m.csv")
    exp = pd.read_csv(tmp_path / "m.csv")
    values = exp.drop(columns=[col for col in exp.columns if not re.search(r"_[xyz](_mm)?$", col)]).to_numpy()
    np.testing.assert_allclose(c.points.reshape(frames, -1), values, rtol=0, atol=1e-9, equal_nan=True)
    df = c.to_pandas()
    assert df.shape == (frames, 3 * markers) and df.index.name == "time_s"
    assert np.isnan(c.points).sum() == exp.isna().sum().sum()
    assert c.analog_to_pandas().shape == (c.analog.shape[1], len(c.analog_labels))
    with pytest.raises(OSError, match="nothing.c3d"):
        exocal.read_c3d(tmp_path / "nothing.c3d")
    (tmp_path / "bad.c3d").write_bytes(b"\x02\x50" + b"\x00" * 10)
    with pytest.raises(ValueError, match="bad.c3d: C3D header"):
        exocal.read_c3d(tmp_path / "bad.c3d")


def test_readme_python_example_runs(tmp_path, monkeypatch):
    """The README's "Use from Python" example, as printed there, in a copy of the example
    lab dataset (datasets/example-lab/, whose paths it names)."""
    text = (ROOT / "README.md").read_text()
    section = text[text.index("## Use from Python"):]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    assert 5 <= len(code.strip().splitlines()) <= 12
    lab = tmp_path / "example-lab"
    shutil.copytree(ROOT / "datasets" / "example-lab", lab)
    monkeypatch.chdir(lab)
    scope = {}
    exec(compile(code, "README.md", "exec"), scope)
    angles = scope["angles"]
    assert isinstance(angles, pd.DataFrame) and len(angles) > 100
    assert {"index_mcp_deg", "index_tip_x_mm", "thumb_ip_deg"} <= set(angles.columns)


def test_track_follows_the_cli_digit_policies(sim, device, cli_links):
    """docs/formats.md §7.1: a recorded digit the links lack, `digits=`, links whose checks failed."""
    index_only = {"time_s": np.arange(3.0), **{c: np.zeros(3) for c in device.sensor_columns("index")}}
    got = exocal.track(exocal.Links.nominal(device), index_only, digits=["index"])
    assert "index_mcp_deg" in got and not any(c.startswith("middle_") for c in got)
    assert list(exocal.track(exocal.Links.nominal(device), index_only, digits="index")) == list(got)
    with pytest.raises(ValueError, match="--digits middle: the recording has no 'middle_\\*' columns"):
        exocal.track(exocal.Links.nominal(device), index_only, digits=["middle"])
    v = json.loads(cli_links)
    del v["digits"]["middle"]
    no_middle = exocal.Links.from_json(json.dumps(v), device)
    with pytest.raises(ValueError, match="the links file has no digit 'middle'"):
        exocal.track(no_middle, sim / MCP)
    with pytest.warns(UserWarning, match="middle"):
        got = exocal.track(no_middle, sim / MCP, digits=["index", "thumb"])
    assert "thumb_ip_deg" in got and not any(c.startswith("middle_") for c in got)
    with pytest.warns(exocal.CalibrationWarning, match="MCP-flexion phase"):
        failed = exocal.calibrate(device, sim / FLAT, sim / FLAT, hand_length_cm=18.5)
    assert failed.checks_failed
    with pytest.raises(ValueError, match="checks failed.*--allow-failed-checks"):
        exocal.track(failed, sim / MCP)
    with pytest.warns(exocal.CalibrationWarning, match="--allow-failed-checks"):
        got = exocal.track(failed, sim / MCP, allow_failed_checks=True)
    assert len(got["time_s"]) > 100


def test_raw_counts_through_the_device_channels_give_the_degree_links(sim, device, tmp_path):
    """The twin's recordings as raw 12-bit counts under the lab device's labels (its
    [exo_channels], converted by the tests' own code) calibrate to the links of the degree
    recordings, from a path and from a DataFrame; a count that is not whole names its place."""
    lab = exocal.Device.load(LAB_DEVICE)
    assert lab.time_column == "TIME" and device.time_column == "time_s"
    assert lab.sensor_columns("index") == ["POT_01", "POT_02", "POT_03", "POT_04"]
    flat = to_counts(pd.read_csv(sim / FLAT, float_precision="round_trip"))
    mcp = to_counts(pd.read_csv(sim / MCP, float_precision="round_trip"))
    assert list(flat.columns[:3]) == ["TIME", "TTL", "POT_01"]
    assert (flat.iloc[:, 2:] % 1 == 0).all().all() and (flat.iloc[:, 2:] > 4000).any().any()
    want = exocal.calibrate(device, str(sim / FLAT), str(sim / MCP), hand_length_cm=18.5)
    flat.to_csv(tmp_path / "flat.csv", index=False)
    mcp.to_csv(tmp_path / "mcp.csv", index=False)
    for f, m in [(flat, mcp), (str(tmp_path / "flat.csv"), str(tmp_path / "mcp.csv"))]:
        got = exocal.calibrate(lab, f, m, hand_length_cm=18.5)
        for d in want.links:
            assert np.allclose(got.links[d], want.links[d], rtol=0, atol=1e-9), d
    bad = flat.copy()
    bad.loc[5, "POT_02"] = 1871.5
    with pytest.raises(ValueError, match=r"row 6, column 4 'POT_02' \(exo_channels.index_beta2\): expected a whole number"):
        exocal.calibrate(lab, bad, mcp, hand_length_cm=18.5)


def test_view_writes_the_page_of_exocal_view(sim, device, cli_links, tmp_path):
    """`exocal.view` from a path and from a DataFrame embeds the data `exocal view` embeds."""
    links = exocal.Links.from_json(cli_links, device)
    rec = sim / "S1/exo/index_mcp_pip_r1.csv"
    (tmp_path / "links.json").write_text(cli_links)
    run_exocal("--quiet", "view", "--device", DEVICE, "--links", tmp_path / "links.json", "--exo", rec,
               "--compare", "nominal", "-o", tmp_path / "cli.html")

    def data(html):
        m = re.search(r'<script type="application/json" id="exocal-data">(.*?)</script>', html, re.S)
        return json.loads(m.group(1))

    cli = data((tmp_path / "cli.html").read_text())
    df = pd.read_csv(rec, float_precision="round_trip")
    out = tmp_path / "py.html"
    for sensors in [rec, df]:
        html = exocal.view(links, sensors, path=out)
        assert out.read_text() == html and "<canvas" in html
        got = data(html)
        assert [m["key"] for m in got["methods"]] == ["calibrated", "nominal"]
        assert got["time_s"] == cli["time_s"] and got["rows"] == cli["rows"]
        for g, c in zip(got["methods"], cli["methods"]):
            assert g["columns"] == c["columns"]
            np.testing.assert_allclose(np.array(g["rows"]), np.array(c["rows"]), rtol=0, atol=1e-6)
    tracked = exocal.track(links, df)
    first = got["methods"][0]
    for c in ("index_mcp_deg", "index_tip_x_mm"):
        k = first["columns"].index(c)
        np.testing.assert_allclose([r[k] for r in first["rows"]], tracked[c][got["rows"]], rtol=0, atol=1e-6)
    with pytest.raises(ValueError, match="compare: expected 'nominal' or 'adaptive', found 'even'"):
        exocal.view(links, rec, compare=["even"])
