"""Run outputs: atomic writes, no overwrite of an earlier run without force, logs without pickle."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

import vlink
from vlink import outputs


def leftovers(folder):
    return [p.name for p in folder.iterdir() if p.name.endswith(".tmp")]


def test_write_json_is_atomic_and_strict(tmp_path):
    path = tmp_path / "metrics.json"
    outputs.write_json(path, {"a": 1, "b": np.float64(2.5), "c": np.arange(2), "d": None})
    assert json.loads(path.read_text()) == {"a": 1, "b": 2.5, "c": [0, 1], "d": None}
    with pytest.raises(vlink.InvalidInput, match="NaN"):
        outputs.write_json(path, {"a": float("nan")})
    with pytest.raises(vlink.InvalidInput):
        outputs.write_json(path, {"a": object()})
    assert json.loads(path.read_text())["a"] == 1  # the earlier file is intact
    assert leftovers(tmp_path) == []


def test_an_interrupted_write_leaves_the_old_file(tmp_path):
    path = tmp_path / "log.txt"
    outputs.write_text(path, "old")
    with pytest.raises(KeyboardInterrupt):
        with outputs.atomic_open(path) as handle:
            handle.write("new, half written")
            raise KeyboardInterrupt
    assert path.read_text() == "old"
    assert leftovers(tmp_path) == []


def test_the_temporary_file_is_in_the_same_folder(tmp_path, monkeypatch):
    seen = []
    real_replace = os.replace

    def spy(source, destination):
        seen.append((os.path.dirname(os.path.abspath(source)), os.path.dirname(os.path.abspath(destination))))
        real_replace(source, destination)

    monkeypatch.setattr(outputs.os, "replace", spy)
    outputs.write_npz(tmp_path / "sub" / "log.npz", {"t": np.arange(3.0)})
    outputs.write_json(tmp_path / "m.json", {})
    assert len(seen) == 2 and all(src == dst for src, dst in seen)


def test_write_npz_round_trip_without_pickle(tmp_path):
    arrays = {"t": np.arange(4) * 0.1, "visible": np.array([[True], [False], [True], [True]]),
              "status": np.array(["ok", "occluded", "ok", "ok"]), "link_sizes": np.array([3])}
    path = outputs.write_npz(tmp_path / "log.npz", arrays)
    assert path == tmp_path / "log.npz" and not (tmp_path / "log.npz.npz").exists()
    back = outputs.read_log(path)
    assert set(back) == set(arrays)
    for key in arrays:
        assert np.array_equal(back[key], arrays[key])
    assert np.array_equal(outputs.read_log(tmp_path)["t"], arrays["t"])  # a run folder works too
    compressed = outputs.write_npz(tmp_path / "c.npz", arrays, compressed=True)
    assert np.array_equal(outputs.read_log(compressed)["status"], arrays["status"])
    with pytest.raises(vlink.InvalidInput):
        outputs.write_npz(tmp_path / "bad.npz", {"x": np.array([{}, 1], dtype=object)})
    assert not (tmp_path / "bad.npz").exists() and leftovers(tmp_path) == []


def test_read_log_errors(tmp_path):
    with pytest.raises(vlink.InvalidInput, match="log"):
        outputs.read_log(tmp_path / "missing.npz")
    (tmp_path / "junk.npz").write_text("not a zip")
    with pytest.raises(vlink.InvalidInput):
        outputs.read_log(tmp_path / "junk.npz")


def test_run_folders_are_never_overwritten_without_force(tmp_path):
    folder = tmp_path / "runs" / "samm"
    assert outputs.prepare_run_folder(folder) == folder
    assert (folder / outputs.RUN_MARKER).exists()
    outputs.write_json(folder / "metrics.json", {"run": 1})
    with pytest.raises(vlink.OutputExists) as caught:
        outputs.prepare_run_folder(folder)
    assert caught.value.path == str(folder) and "--force" in str(caught.value)
    assert isinstance(caught.value, FileExistsError)
    assert json.loads((folder / "metrics.json").read_text()) == {"run": 1}
    outputs.prepare_run_folder(folder, force=True)
    outputs.write_json(folder / "metrics.json", {"run": 2})
    assert json.loads((folder / "metrics.json").read_text()) == {"run": 2}


def test_an_empty_existing_folder_is_fine_and_a_file_is_not(tmp_path):
    (tmp_path / "empty").mkdir()
    outputs.prepare_run_folder(tmp_path / "empty")
    (tmp_path / "file").write_text("x")
    with pytest.raises(vlink.InvalidInput):
        outputs.prepare_run_folder(tmp_path / "file", force=True)
