"""The Python module against the command line: `step` equals `stealthcov step` on the same states,
and a short E-circle stepped from Python equals `stealthcov run` row by row."""
import csv
import json
import math
import os
import subprocess
import tempfile

import numpy as np
import pytest

import stealthcov

BINARY = os.environ["STEALTHCOV_BINARY"]
SOURCE = os.environ["STEALTHCOV_SOURCE_DIR"]
HALF_PI = math.pi / 2
CIRCLE_DRONES = [
    [1.0, 0.0, 2.2, 0.0, HALF_PI],
    [-0.5, 0.8660254037844386, 2.2, 2.0943951023931953, HALF_PI],
    [-0.5, -0.8660254037844386, 2.2, -2.0943951023931953, HALF_PI],
]
COARSE = {"grid": {"cell_size": 0.4, "yaw_bins": 7, "pitch_bins": 3}}


def cli_step(request, directory):
    path = os.path.join(directory, "state.json")
    with open(path, "w") as f:
        json.dump(request, f)
    return json.loads(subprocess.run([BINARY, "step", path], check=True, capture_output=True, text=True).stdout)


def assert_same(python, cli, where="out"):
    """Every key and value of the CLI's JSON in the module's dict, numbers to 1e-12."""
    if isinstance(cli, dict):
        assert set(python.keys()) == set(cli.keys()), where
        for key in cli:
            assert_same(python[key], cli[key], f"{where}.{key}")
    elif isinstance(cli, list) and cli and all(isinstance(x, (int, float)) or isinstance(x, list) for x in cli) \
            and isinstance(python, np.ndarray):
        np.testing.assert_allclose(python, np.array(cli, dtype=float), rtol=1e-12, atol=1e-12, err_msg=where)
    elif isinstance(cli, list):
        assert len(python) == len(cli), where
        for k, (a, b) in enumerate(zip(python, cli)):
            assert_same(a, b, f"{where}[{k}]")
    elif isinstance(cli, bool) or isinstance(cli, str):
        assert python == cli, where
    else:
        assert python == pytest.approx(cli, rel=1e-12, abs=1e-12), where


@pytest.mark.parametrize("u_h", [[0.0] * 5, [0.3, -0.2, 0.05, 0.1, -0.05], [0.5, 0.5, 0.5, 0.15, 0.15]])
def test_step_equals_the_command_line(u_h):
    rng = np.random.default_rng(7)
    drones = np.array(CIRCLE_DRONES) + rng.uniform(-0.1, 0.1, (3, 5)) * [1, 1, 0.5, 1, 0]
    with tempfile.TemporaryDirectory() as directory:
        cli = cli_step({"drones": drones.tolist(), "u_h": u_h, "phi": 0.7, "config": COARSE}, directory)
    assert_same(stealthcov.step(drones, np.array(u_h), 0.7, COARSE), cli)


def test_step_takes_phi_as_an_array_like_the_file_form():
    drones = np.array(CIRCLE_DRONES)
    probe = stealthcov.step(drones, np.zeros(5), 1.0, COARSE)
    phi = np.random.default_rng(3).uniform(0.0, 1.0, probe["m"])
    with tempfile.TemporaryDirectory() as directory:
        phi.astype("<f8").tofile(os.path.join(directory, "phi.bin"))
        cli = cli_step({"drones": drones.tolist(), "u_h": [0.1, 0, 0, 0, 0], "phi": {"file": "phi.bin"},
                        "config": COARSE}, directory)
    assert_same(stealthcov.step(drones, np.array([0.1, 0, 0, 0, 0]), phi, COARSE), cli)


def test_errors_name_the_key():
    drones = np.array(CIRCLE_DRONES)
    with pytest.raises(ValueError, match="cell_size"):
        stealthcov.step(drones, np.zeros(5), 1.0, {"grid": {"cell_size": -1}})
    with pytest.raises(ValueError, match="not_a_key"):
        stealthcov.step(drones, np.zeros(5), 1.0, {"not_a_key": 1})
    with pytest.raises(ValueError, match="outside"):
        stealthcov.step(drones, np.zeros(5), np.full(stealthcov.step(drones, np.zeros(5), 1.0, COARSE)["m"], 2.0), COARSE)
    with pytest.raises(ValueError, match=r"\(n, 5\)"):
        stealthcov.step(np.zeros((3, 4)), np.zeros(5))
    with pytest.raises(ValueError, match="mode"):
        stealthcov.Simulation({"drones": {"initial": CIRCLE_DRONES}}, "sideways")


def test_a_short_e_circle_from_python_equals_the_cpp_run():
    config = {"scenario": {"name": "py_circle", "duration": 3.0, "variants": ["exact"]},
              "drones": {"initial": CIRCLE_DRONES},
              "operator": {"input": {"type": "circle", "omega": 0.05}}}
    with tempfile.TemporaryDirectory() as directory:
        path = os.path.join(directory, "circle.json")  # JSON is YAML
        with open(path, "w") as f:
            json.dump(config, f)
        subprocess.run([BINARY, "run", path, "--out", directory], check=True, capture_output=True)
        [timeseries] = [os.path.join(root, name) for root, _, names in os.walk(directory)
                        for name in names if name == "timeseries.csv"]
        with open(timeseries) as f:
            rows = list(csv.DictReader(f))

    simulation = stealthcov.Simulation(config)
    assert simulation.total_steps == len(rows) == 60
    for row in rows:
        record = simulation.step()
        assert record["t"] == pytest.approx(float(row["t"]), abs=1e-12)
        assert record["J"] == pytest.approx(float(row["J"]), rel=1e-12)
        assert record["pos_dev"] == pytest.approx(float(row["pos_dev"]), abs=1e-15)
        for i in range(3):
            for k, field in enumerate(["x", "y", "z", "yaw", "pitch"]):
                assert record["state"][i, k] == pytest.approx(float(row[f"d{i}_{field}"]), abs=1e-12)
                assert record["u_a"][i, k] == pytest.approx(float(row[f"d{i}_ua_{['x', 'y', 'z', 'yaw', 'pitch'][k]}"]), abs=1e-12)
        for k, field in enumerate(["vx", "vy", "vz", "wh", "wv"]):
            assert record["u_h"][k] == pytest.approx(float(row[f"uh_{field}"]), abs=1e-12)
            assert record["u_h_applied"][k] == pytest.approx(float(row[f"uha_{field}"]), abs=1e-12)
        assert record["outcome"] == row["outcome"]
    assert simulation.finished
    state = simulation.state
    assert state.shape == (3, 5) and not state.flags.writeable
    phi = simulation.phi
    assert phi.dtype == np.float32 and phi.shape == (672000,)
    assert simulation.J == pytest.approx(float(np.mean(phi, dtype=np.float64)), rel=1e-9)
