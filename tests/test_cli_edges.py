"""Command-line edges and malformed input, each in its own process: one line, exit 2, in seconds.

Every case here fails validation before any simulation, so a process costs an interpreter start
and the imports (no kernel is compiled or run).
"""

import os
import subprocess
import sys
import time

import pytest

TIMEOUT_S = 60  # generous for a loaded 2-core machine; each case takes ~1-3 s


def qsatnet(*argv, cwd=None, code=None, env=None):
    """Run ``python -m qsatnet ARGV`` (or ``python -c CODE``) and return the finished process."""
    cmd = [sys.executable, "-c", code] if code else [sys.executable, "-m", "qsatnet", *argv]
    start = time.perf_counter()
    proc = subprocess.run(cmd, check=False, capture_output=True, cwd=cwd, timeout=TIMEOUT_S,
                          env=None if env is None else {**os.environ, **env})
    proc.wall_s = time.perf_counter() - start
    return proc


def assert_one_line_error(proc, *fragments):
    err = proc.stderr.decode("utf-8", "replace")
    assert proc.returncode == 2, (proc.returncode, err)
    assert err.startswith("qsatnet: error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err
    for fragment in fragments:
        assert fragment in err, err
    return err


def write(path, data):
    path.write_bytes(data if isinstance(data, bytes) else data.encode())
    return str(path)


# -- the named edges ----------------------------------------------------------------------------


@pytest.mark.parametrize("command", [["optimize", "--method", "ga", "--orbits", "2"],
                                     ["baseline", "equispaced", "--orbits", "2"],
                                     ["study", "--quick"]])
def test_dask_without_the_extra_names_the_install_command(tmp_path, command):
    # Hide dask as an environment without the extra would: its import fails.
    argv = [*command, "--dask", "local:1"] + (
        ["--out", str(tmp_path / "s")] if command[0] == "study" else
        ["--store", str(tmp_path / "r.sqlite")])
    code = ("import sys; sys.modules['dask'] = None; sys.modules['distributed'] = None; "
            f"sys.argv = ['qsatnet', *{argv!r}]; from qsatnet.cli import entry; entry()")
    proc = qsatnet(code=code)
    assert_one_line_error(proc, 'pip install "qsatnet[dask]"')
    assert not (tmp_path / "r.sqlite").exists() and not (tmp_path / "s").exists()


def test_closed_output_pipe_ends_quietly(tmp_path):
    # `qsatnet stations population | head -1`: the reader leaves after one line.
    proc = subprocess.Popen([sys.executable, "-m", "qsatnet", "stations", "population"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()  # the reader is gone before the first write
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=TIMEOUT_S) == 141  # 128 + SIGPIPE, as a shell reports for `cat`
    assert err == ""


def test_closed_output_pipe_through_head(tmp_path):
    proc = subprocess.run(
        f"'{sys.executable}' -m qsatnet stations population | head -1; "
        "echo \"status ${PIPESTATUS[0]}\"",
        shell=True, executable="/bin/bash", check=False, capture_output=True, text=True, timeout=TIMEOUT_S,
    )
    first, status = proc.stdout.splitlines()
    # 141 if head left before qsatnet wrote everything, 0 if the pipe buffer took it all first.
    assert first == "name,lat_deg,lon_deg" and status in ("status 141", "status 0")
    assert proc.stderr == ""


@pytest.mark.parametrize("orbits", ["3", "0", "2"])
def test_brute_force_refuses_other_than_one_plane(tmp_path, orbits):
    proc = qsatnet("baseline", "brute-force", "--orbits", orbits, "--store",
                   str(tmp_path / "r.sqlite"))
    assert_one_line_error(proc, f"--orbits {orbits}", "one plane")
    assert not (tmp_path / "r.sqlite").exists()


@pytest.mark.parametrize("flag, command", [
    ("--workers", ["optimize", "--method", "ga", "--orbits", "2"]),
    ("--workers", ["baseline", "equispaced", "--orbits", "2"]),
    ("--workers", ["study"]),
])
def test_workers_zero(tmp_path, flag, command):
    proc = qsatnet(*command, flag, "0", cwd=tmp_path)
    assert_one_line_error(proc, "--workers", "0")
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("argv, fragment", [
    (["optimize", "--method", "ga", "--orbits", "0"], "D = 0"),
    (["baseline", "equispaced", "--orbits", "0"], "--orbits 0"),
    (["study", "--orbits", "0"], "0"),
    (["study", "--stations", ""], "--stations ''"),
    (["study", "--orbits", ""], "--orbits ''"),
    (["study", "--methods", " , "], "--methods"),
])
def test_empty_and_zero_lists(tmp_path, argv, fragment):
    assert_one_line_error(qsatnet(*argv, cwd=tmp_path), fragment)
    assert os.listdir(tmp_path) == []


def test_workers_help_states_the_semantics():
    out = qsatnet("optimize", "--help").stdout.decode()
    flat = " ".join(out.split())
    assert "random search gives the same run for any N, and so does ga" in flat
    assert "propose N points per step, so their run differs by design" in flat


# -- malformed and extreme input -----------------------------------------------------------------

BIG = str(2**64)


@pytest.mark.parametrize("argv, fragment", [
    (["simulate", "--duration-h", "nan"], "duration_s"),
    (["simulate", "--duration-h", "inf"], "duration_s"),
    (["simulate", "--duration-h", "1e20"], "duration_s"),
    (["simulate", "--duration-h", "1000000"], "limit of 2000000 samples per run"),
    (["simulate", "--duration-h", "1e10"], "duration_s"),
    (["simulate", "--step-s", "1e-308"], "step_s"),
    (["simulate", "--step-s", "5e-324"], "step_s"),
    (["simulate", "--altitude-km", "1e154"], "altitude_km"),
    (["simulate", "--altitude-km", "1e308"], "altitude_km"),
    (["simulate", "--altitude-km=-inf"], "altitude_km"),
    (["simulate", "--altitude-km", "5e-324"], "altitude_km"),
    (["simulate", "--min-elevation-deg", "nan"], "min_elevation_deg"),
    (["simulate", "--orbit", f"53:{BIG}"], "limit of 100000 satellites"),
    (["simulate", "--orbit", "53:60000", "--orbit", "60:60000"], "limit of 100000 satellites"),
    (["simulate", "--orbit", "53:1e3"], "whole number"),
    (["simulate", "--orbit", "nan:3"], "inclination"),
    (["simulate", "--orbit", "53:3:inf"], "RAAN"),
    (["simulate", "--station-seed", BIG, "--stations", "random-land"], BIG),
    (["optimize", "--method", "ga", "--orbits", "2", "--budget", BIG], "--budget"),
    (["optimize", "--method", "ga", "--orbits", "2", "--seed", BIG], "--seed"),
    (["optimize", "--method", "ga", "--orbits", "2", "--seed", "-1"], "--seed"),
    (["optimize", "--method", "ga", "--orbits", BIG], "--orbits"),
    (["optimize", "--method", "ga", "--orbits", "101"], "D = 101"),
    (["optimize", "--method", "ga", "--orbits", "2", "--workers", BIG], "--workers"),
    (["optimize", "--method", "ga", "--orbits", "2", "--min-sats", BIG], "--min-sats"),
    (["baseline", "brute-force", "--step-deg", "1e-308"], "--step-deg"),
    (["baseline", "brute-force", "--step-deg", "nan"], "--step-deg"),
    (["study", "--seeds", BIG], "--seeds"),
    (["study", "--budget", BIG], "--budget"),
])
def test_extreme_numbers(tmp_path, argv, fragment):
    proc = qsatnet(*argv, cwd=tmp_path)
    assert_one_line_error(proc, fragment)
    assert proc.wall_s < TIMEOUT_S
    assert os.listdir(tmp_path) == []


def test_satellites_times_stations_limit(tmp_path):
    rows = "".join(f"s{i},{i % 80},{i % 170}\n" for i in range(200))
    csv = write(tmp_path / "many.csv", "name,lat_deg,lon_deg\n" + rows)
    proc = qsatnet("simulate", "--orbit", "53:50001", "--stations", csv)
    assert_one_line_error(proc, "50001 satellites x 200 stations", "limit of 10000000")
    out = tmp_path / "out"
    proc = qsatnet("optimize", "--method", "ga", "--orbits", "1", "--orbit", "53:50001",
                   "--stations", csv, "--store", str(out))
    assert_one_line_error(proc, "satellites x stations")
    assert not out.exists()


def test_long_value_is_not_echoed_in_full(tmp_path):
    # 100 kB instead of 10 MB keeps one argument under the system's limit (128 kB).
    huge = "x" * 100_000
    for argv in (["simulate", "--orbit", huge], ["simulate", "--altitude-km", huge],
                 ["simulate", "--stations", huge], ["frobnicate" + huge]):
        err = assert_one_line_error(qsatnet(*argv, cwd=tmp_path))
        assert len(err) < 1000, len(err)


def test_long_value_in_a_file_is_not_echoed_in_full(tmp_path):
    toml = write(tmp_path / "s.toml", f'scheduler = "{"y" * 10_000_000}"\n')
    err = assert_one_line_error(qsatnet("simulate", "--config", toml), "scheduler")
    assert len(err) < 1000
    csv = write(tmp_path / "st.csv", f"name,lat_deg,lon_deg\nA,{'9' * 1_000_000},0\n")
    err = assert_one_line_error(qsatnet("simulate", "--stations", csv), "line 2")
    assert len(err) < 1000


@pytest.mark.parametrize("body, fragment", [
    ("altitude_km = [550]\n", "must be a number"),
    ('altitude_km = "550"\n', "must be a number"),
    ("altitude_km = true\n", "must be a number"),
    ("station_seed = 1.5\n", "whole number"),
    ("j2 = 1\n", "true or false"),
    ("stations = 3\n", "must be a string"),
    ("[altitude_km]\nvalue = 1\n", "must be a number"),
    ("[extra]\nkey = 1\n", "unknown key 'extra'"),
    ("orbits = 5\n", "list of planes"),
    ('orbits = "53:22"\n', "list of planes"),
    ("orbits = [[53]]\n", "malformed"),
    ("[[orbits]]\ninclination_deg = [53]\ncount = 2\n", "inclination_deg"),
    ('[[orbits]]\ninclination_deg = 53\ncount = "2"\n', "count"),
    ("[[orbits]]\ninclination_deg = 53\ncount = inf\n", "count"),
    ("[[orbits]]\ninclination_deg = nan\ncount = 2\n", "inclination_deg"),
    ("[[orbits]]\ninclination_deg = 53\ncount = 2\n[orbits.deeper]\nx = 1\n", "deeper"),
    ("a = " + "[" * 5000 + "]" * 5000 + "\n", "nested too deeply"),
    ("tx_radius_m = 1e308\n", "tx_radius_m"),
    ("altitude_km = 1e154\n", "altitude_km"),
    ("repetition_rate_hz = 1e308\n", "repetition_rate_hz"),
    ("mean_photon_number = 5e-324\nmin_rate_epr_per_s = 0\n", None),
    ("station_seed = 18446744073709551616\n", None),
])
def test_malformed_toml(tmp_path, body, fragment):
    path = write(tmp_path / "s.toml", body)
    proc = qsatnet("simulate", "--config", path, "--duration-h", "0.01")
    if fragment is None:  # TOML itself refuses the value, or the value is valid
        assert proc.returncode in (0, 2) and b"Traceback" not in proc.stderr
        if proc.returncode == 2:
            assert_one_line_error(proc)
        return
    assert_one_line_error(proc, fragment)


@pytest.mark.parametrize("data, fragment", [
    (b"\x00\x01\x02\xff\xfe binary", "not UTF-8"),
    (b"altitude_km = 600\nstations = \"caf\xe9\"\n", "not UTF-8"),
    (b"\x89PNG\r\n\x1a\n" + bytes(range(256)), "not UTF-8"),
    (b"altitude_km = 600\x00\n", "not valid TOML"),
])
def test_binary_toml(tmp_path, data, fragment):
    path = write(tmp_path / "s.toml", data)
    assert_one_line_error(qsatnet("simulate", "--config", path), fragment)


@pytest.mark.parametrize("data, fragment", [
    (b"\x00\x01\x02\xff\xfe binary", "not UTF-8"),
    (b"name,lat_deg,lon_deg\nK\xf6ln,50.9,6.9\n", "not UTF-8"),
    (b"name,lat_deg,lon_deg\nA,1\x00,2\n", "line"),
    (b"name,lat_deg,lon_deg,altitude_m\nA,10,20,-6371000\n", "altitude_m"),
    (b"name,lat_deg,lon_deg,altitude_m\nA,10,20,9001\n", "[-500, 9000]"),
    (b"name,lat_deg,lon_deg,altitude_m\nA,10,20,nan\n", "altitude_m"),
])
def test_binary_and_unphysical_csv(tmp_path, data, fragment):
    path = write(tmp_path / "st.csv", data)
    assert_one_line_error(qsatnet("simulate", "--stations", path), fragment)
    assert_one_line_error(qsatnet("stations", path), fragment)


def test_names_and_paths_that_are_not_utf8_or_unprintable(tmp_path):
    bad_bytes = os.fsdecode(b"caf\xe9.sqlite")  # a surrogate escape, as argv delivers it
    cases = [
        (["optimize", "--method", "ga", "--orbits", "1", "--run", bad_bytes], "--run"),
        (["optimize", "--method", "ga", "--orbits", "1", "--run", "a\nb"], "unprintable"),
        (["optimize", "--method", "ga", "--orbits", "1", "--run", "bell\x07"], "unprintable"),
        (["optimize", "--method", "ga", "--orbits", "1", "--store", bad_bytes], "not valid UTF-8"),
        (["runs", "--store", "runs\x1b[2J.sqlite"], "unprintable"),
        (["simulate", "--config", bad_bytes], "--config"),
        (["simulate", "--stations", os.fsdecode(b"\xff.csv")], "--stations"),
        (["study", "--out", "out\tdir"], "--out"),
        (["report", bad_bytes], "DIR"),
    ]
    for argv, fragment in cases:
        argv_bytes = [os.fsencode(a) for a in argv]
        proc = subprocess.run([sys.executable, "-m", "qsatnet", *argv_bytes], check=False,
                              capture_output=True,
                              cwd=tmp_path, timeout=TIMEOUT_S)
        assert_one_line_error(proc, fragment)
    assert os.listdir(tmp_path) == []
