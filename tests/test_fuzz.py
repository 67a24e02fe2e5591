"""Property-based tests: the command line's parse-and-validate layer and TOML scenarios.

Generated argument lists and scenario values must end in a valid result or one clean
:class:`QsatnetError` (CLI: exit code 0 or 2, one stderr line when 2), never another exception.
The command functions are replaced after validation so that no example simulates anything.
"""

import math
import string

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from qsatnet import cli
from qsatnet.errors import QsatnetError
from qsatnet.scenario import Scenario

NASTY_TEXT = st.one_of(
    st.sampled_from(["", " ", "0", "-1", "1", "2", "nan", "inf", "-inf", "1e308", "-1e308",
                     "5e-324", "1e-308", str(2**64), str(-(2**64)), "1e20", "53:22", "53:0",
                     "190:1", "nan:3", "53:3:inf", f"53:{2**64}", ",", "population",
                     "random-land", "x.csv", "a\nb", "\x00", "\udcff", "\x1b[2J", "é" * 3,
                     "x" * 5000, "ga", "bo-lcb", "local:1", "1,2", "1,,2", "--json"]),
    st.text(alphabet=string.printable, max_size=12),
    st.text(max_size=8),
)

FLAGS = {
    "simulate": ["--orbit", "--altitude-km", "--duration-h", "--step-s", "--min-elevation-deg",
                 "--scheduler", "--stations", "--station-seed", "--config"],
    "optimize": ["--method", "--orbits", "--budget", "--seed", "--workers", "--min-sats",
                 "--allocation", "--run", "--store", "--orbit", "--duration-h", "--step-s",
                 "--stations"],
    "baseline": ["--orbits", "--step-deg", "--workers", "--run", "--store", "--duration-h"],
    "study": ["--stations", "--orbits", "--methods", "--seeds", "--budget", "--workers", "--out"],
    "runs": ["--store"],
    "stations": ["--station-seed"],
}
SWITCHES = ["--json", "--quick", "--bogus"]


@st.composite
def argv_lists(draw):
    command = draw(st.sampled_from(sorted(FLAGS) + ["frobnicate"]))
    argv = [command]
    if command == "baseline":
        argv.append(draw(st.sampled_from(["equispaced", "brute-force", "other"])))
    if command == "stations":
        argv.append(draw(NASTY_TEXT))
    for _ in range(draw(st.integers(0, 4))):
        flag = draw(st.sampled_from(FLAGS.get(command, ["--x"]) + SWITCHES))
        argv.append(flag)
        if flag not in SWITCHES:
            argv.append(draw(NASTY_TEXT))
    return argv


@pytest.fixture
def no_work(monkeypatch, tmp_path):
    """Commands validate their input, then stop before any simulation, store or file."""
    monkeypatch.chdir(tmp_path)

    class Validated(Exception):
        pass

    def stop(*args, **kwargs):
        raise Validated

    # After parsing, each command validates (scenario, stations, limits) and then reaches one
    # of these: stop there.
    monkeypatch.setattr(cli, "_executor", stop)
    monkeypatch.setattr(cli, "_open_store", stop)
    monkeypatch.setattr(cli, "_compile_notice", lambda: None, raising=False)
    from qsatnet import simulation

    monkeypatch.setattr(simulation, "simulate", stop)
    return Validated


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(argv=argv_lists())
def test_cli_parse_and_validate_never_raises(argv, no_work, capsys):
    try:
        code = cli.main(argv)
    except no_work:
        code = 0  # valid as far as validation goes
    except SystemExit as exc:  # --help / --version
        code = exc.code
    err = capsys.readouterr().err
    assert code in (0, 2), (argv, code, err)
    if code == 2:
        assert err.startswith("qsatnet: error: ") and err.count("\n") == 1, (argv, err)
        assert len(err) < 1000
        assert "Traceback" not in err


# -- TOML scenarios ------------------------------------------------------------------------------

NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.sampled_from([0, 1, 2, 20, 550.0, 1e308, 5e-324, 1e-308, 2**64, 90.0, 180.0]),
)
TOML_VALUES = st.recursive(
    st.one_of(NUMBERS, st.booleans(), st.text(max_size=10), st.just("population")),
    lambda inner: st.one_of(st.lists(inner, max_size=3),
                            st.dictionaries(st.text(max_size=6), inner, max_size=3)),
    max_leaves=6,
)
ORBITS = st.one_of(
    st.lists(st.fixed_dictionaries({"inclination_deg": NUMBERS, "count": NUMBERS},
                                   optional={"raan_deg": NUMBERS, "extra": TOML_VALUES}),
             max_size=3),
    st.lists(st.lists(NUMBERS, min_size=1, max_size=4), max_size=3),
    st.lists(st.text(max_size=12), max_size=2),
    TOML_VALUES,
)
FIELDS = [f for f in Scenario.field_names() if f != "orbits"]


@st.composite
def scenario_dicts(draw):
    data = {}
    for name in draw(st.lists(st.sampled_from(FIELDS), max_size=5, unique=True)):
        data[name] = draw(st.one_of(NUMBERS, TOML_VALUES))
    if draw(st.booleans()):
        data["orbits"] = draw(ORBITS)
    if draw(st.integers(0, 9)) == 0:
        data[draw(st.text(max_size=6))] = draw(TOML_VALUES)
    return data


@settings(max_examples=300, deadline=None)
@given(data=scenario_dicts())
def test_scenario_from_dict_is_valid_or_a_clean_error(data):
    try:
        scenario = Scenario.from_dict(data)
    except QsatnetError as exc:
        assert len(str(exc)) < 2000
        return
    # A scenario that passed validation is usable: its derived sizes are finite and in range.
    assert 1 <= scenario.n_samples <= 2_000_000
    assert 1 <= scenario.n_satellites <= 100_000
    assert all(0 <= o.inclination_deg <= 180 and math.isfinite(o.raan_deg) for o in scenario.orbits)
    assert Scenario.from_dict(scenario.to_dict()) == scenario


def _toml_literal(value):
    """``value`` written as TOML (numbers TOML cannot hold come out as strings)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return {"inf": "inf", "-inf": "-inf", "nan": "nan"}.get(repr(value), repr(value))
    if isinstance(value, str):
        return '"' + value.encode("unicode_escape").decode("ascii").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml_literal(v) for v in value) + "]"
    return "{" + ", ".join(f'"{k}" = {_toml_literal(v)}' for k, v in value.items()) + "}"


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=scenario_dicts(), junk=st.binary(max_size=20))
def test_scenario_from_toml_is_valid_or_a_clean_error(tmp_path, data, junk):
    text = "".join(f'"{k.encode("unicode_escape").decode("ascii")}" = {_toml_literal(v)}\n'
                   for k, v in data.items() if k.isprintable() and '"' not in k)
    path = tmp_path / "s.toml"
    path.write_bytes(text.encode() + (junk if junk and junk[0] % 2 else b""))
    try:
        Scenario.from_toml(path)
    except QsatnetError:
        pass
