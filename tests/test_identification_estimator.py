"""`identification.Calibrator` as a scikit-learn estimator: hyper-parameters stored unchanged, checked in `fit`
(errors name the Python argument), `clone`/`get_params`/`set_params`, the fit config file generated from the
same names, learned attributes (warnings included) set by `fit`; and the package's public names.

The fits here are tiny (the toy model of tests/toy_model.py, closed loop only, two parameters, 0.6 s runs).
"""

from __future__ import annotations

import ast
import inspect
import re
from pathlib import Path

import numpy as np
import pytest
from sklearn.base import clone

import identification
from bench_data.errors import BadInputError
from identification import Calibrator, IntegratorOptions, WindowSpec
from identification.calibrator import NOT_SETTINGS
from identification.config import calibrator_kwargs, fit_config_model, load_fit_config
from identification.data import RunData
from identification.simulator import Simulator, full_dae
from tests.toy_model import ToyParameters, bench_stimulus, build_toy_model

MODEL = build_toy_model()
NOMINAL = ToyParameters.nominal()
OUTPUTS = ("rod_position", "delta_p", "p1", "p2", "spool_position", "coil_current_1")
PARAMS = ["valve_gain", "bulk_modulus"]


def _runs(serial: str | None = "TOY-1", duration: float = 0.6) -> list[RunData]:
    """Noise-free IDAS runs of the nominal toy unit at three supply/load conditions."""
    dae = full_dae(MODEL, OUTPUTS)
    runs = []
    for supply, load in ((300e5, 0.0), (345e5, 2e4), (320e5, 4e4)):
        st = bench_stimulus(duration, 500.0, supply, load)
        U = np.column_stack([st[n] for n in MODEL.input_names])
        sim = Simulator(dae, len(U), 1 / 500.0, [], method="idas", options=IntegratorOptions(1e-9, 1e-10),
                        x_scale=np.array(list(MODEL.integrator_state_scale.values())))
        Y = sim.simulate(MODEL.initial_state(NOMINAL, U[0])[0], np.zeros(1), NOMINAL.values, U)
        channels = {n: st[n] for n in MODEL.input_names} | {o: Y[:, k] for k, o in enumerate(OUTPUTS)}
        runs.append(RunData(f"s{supply / 1e5:.0f}", st["time"], channels,
                            {"serial_number": serial} if serial else {}))
    return runs


def _small(**kw) -> Calibrator:
    settings = dict(model=MODEL, table=NOMINAL, params=PARAMS, stages=(), consider=False, max_iter=5,
                    window=WindowSpec(lengths_s=(None,), start_s=0.0, rate_hz=100.0, burn_in_s=0.0),
                    integrator=IntegratorOptions(rtol=1e-9, atol=1e-10))
    return Calibrator(**{**settings, **kw})


@pytest.fixture(scope="module")
def runs():
    return _runs()


# --- the estimator contract ----------------------------------------------------------------------------------

def test_get_params_lists_every_constructor_argument():
    names = [n for n in inspect.signature(Calibrator.__init__).parameters if n != "self"]
    assert sorted(Calibrator().get_params()) == sorted(names)
    assert all(p.kind is inspect.Parameter.KEYWORD_ONLY
               for n, p in inspect.signature(Calibrator.__init__).parameters.items() if n != "self")


def test_clone_round_trips_the_parameters_and_init_stores_them_unchanged():
    window = WindowSpec(lengths_s=(1.0, None), start_s=0.5, rate_hz=50.0)
    holdout = ["a", "b"]
    cal = Calibrator(params=["h_leak"], holdout=holdout, window=window, threads=3, box=2.0, nuisance="none")
    assert cal.holdout is holdout and cal.window is window  # stored as given, not copied or converted
    twin = clone(cal)
    assert twin is not cal
    assert twin.get_params() == cal.get_params()
    assert twin.window == window and twin.holdout == ["a", "b"]
    assert not hasattr(twin, "result_")


def test_bad_values_are_stored_by_init_and_refused_by_fit_naming_the_argument(runs):
    cases = [
        ({"window": WindowSpec(rate_hz=-1.0)}, "window.rate_hz: must be a positive number or None, got -1.0"),
        ({"window": WindowSpec(lengths_s=())},
         "window.lengths_s: must be a non-empty sequence of durations (s), got ()"),
        ({"window": WindowSpec(start_s="soon")},
         'window.start_s: must be "auto" or a time >= 0 (s), got \'soon\''),
        ({"integrator": IntegratorOptions(rtol=0.5)},
         "integrator.rtol: must be a positive number below 0.01, got 0.5"),
        ({"nuisance": "both"}, "nuisance: must be one of shared, per-run, none, got 'both'"),
        ({"threads": 0}, "threads: must be an integer from 1 to 64, got 0"),
        ({"substeps": 2.5}, "substeps: must be an integer from 1 to 64, got 2.5"),
        ({"box": float("nan")}, "box: must be a positive number, got nan"),
        ({"holdout": "s300"}, "holdout: must be a sequence of names (strings), got 's300'"),
        ({"params": ["leak_gapp"]}, "params: unknown parameter 'leak_gapp' (see the parameter table)"),
        ({"params": []},
         "params: names no parameter; name at least one, or give None for the model's default set"),
        ({"holdout": ["s999"]}, "holdout: no run named 's999' among s300, s345, s320"),
        ({"stages": ["valve"]}, "stages: unknown stage 'valve' (known: actuator, closed-loop, servo-valve)"),
        ({"window": {"rate_hz": 50.0}}, "window: must be an identification.WindowSpec, got dict"),
    ]
    for kw, message in cases:
        cal = _small(**kw)  # __init__ accepts anything
        with pytest.raises(BadInputError) as err:
            cal.fit(runs)
        assert str(err.value) == message
        assert not hasattr(cal, "result_")


def test_a_table_of_another_model_is_refused(runs):
    from workbench.model import ParameterSet

    with pytest.raises(BadInputError, match=r"^table: its parameters are not the model's param_names"):
        _small(table=ParameterSet.nominal()).fit(runs)


def test_set_params_then_fit_uses_the_new_values(runs):
    cal = _small()
    cal.set_params(window=WindowSpec(lengths_s=(None,), start_s=0.0, rate_hz=50.0, burn_in_s=0.0),
                   params=["valve_gain"])
    assert cal.fit(runs) is cal
    assert [p.name for p in cal.parameters_] == ["valve_gain"]
    assert cal.problem_.experiments[0].average == 10  # 500 Hz runs compared at 50 Hz
    assert cal.result_.settings["window"]["rate_hz"] == 50.0
    cal.set_params(window=WindowSpec(lengths_s=(None,), start_s=0.0, rate_hz=100.0, burn_in_s=0.0))
    cal.fit(runs)
    assert cal.problem_.experiments[0].average == 5
    # the nominal unit's own runs, noise-free: the estimate is the nominal value
    assert cal.estimates_["valve_gain"] == pytest.approx(NOMINAL.values[NOMINAL.names.index("valve_gain")],
                                                         rel=1e-4)


def test_fit_sets_its_learned_attributes_and_records_defaulted_values_as_warnings():
    runs = _runs(serial=None)
    cal = _small(window=WindowSpec(lengths_s=(None,), start_s="auto", rate_hz=100.0, burn_in_s=0.0)).fit(runs)
    for name in ("result_", "parameters_", "estimates_", "confidence_intervals_", "determination_", "covariance_",
                 "calibrated_table_", "validation_", "simulations_", "leakage_", "excluded_", "warnings_", "log_",
                 "window_offsets_", "input_defaults_", "solver_result_", "problem_", "considered_"):
        assert hasattr(cal, name), name
    assert cal.leakage_ == [] and cal.excluded_ == {}
    assert "no run names its unit (metadata serial_number); the result names no unit" in cal.warnings_
    for r in runs:
        assert f"{r.name}: no 'phase_at_zero' in the run metadata; its window starts at 0 s" in cal.warnings_
    assert cal.result_.warnings == tuple(cal.warnings_)
    assert all(f"warning: {w}" in cal.log_ for w in cal.warnings_)


def test_a_fit_with_nothing_defaulted_records_no_warning(runs):
    cal = _small().fit(runs)
    assert all(p.determination == "determined" for p in cal.parameters_)
    assert cal.warnings_ == [] and cal.result_.warnings == ()


# --- the fit config file ----------------------------------------------------------------------------------------

def test_the_config_file_has_the_constructor_s_names():
    keys = set(fit_config_model().model_fields)
    assert keys == set(Calibrator().get_params()) - set(NOT_SETTINGS)
    window = fit_config_model().model_fields["window"].annotation.__args__[0]
    assert set(window.model_fields) == set(WindowSpec.__dataclass_fields__)


def test_a_config_file_builds_the_same_calibrator(tmp_path):
    cfg = tmp_path / "fit.toml"
    cfg.write_text('params = ["h_leak"]\nholdout = ["x"]\nthreads = 2\n[window]\nlengths_s = [1.0, 2.0]\n'
                   'rate_hz = 50.0\n[integrator]\nrtol = 1e-6\n', encoding="utf-8")
    got = Calibrator(**load_fit_config(cfg)).get_params()
    want = Calibrator(params=["h_leak"], holdout=["x"], threads=2,
                      window=WindowSpec(lengths_s=(1.0, 2.0), rate_hz=50.0),
                      integrator=IntegratorOptions(rtol=1e-6)).get_params()
    assert got == want


def test_a_bad_config_value_names_the_file_and_the_key(tmp_path):
    cfg = tmp_path / "fit.toml"
    cfg.write_text("[window]\nrate_hz = 0.0\n", encoding="utf-8")
    with pytest.raises(BadInputError) as err:
        load_fit_config(cfg)
    assert str(err.value) == f"{cfg}: key window.rate_hz: must be a positive number or None, got 0.0"
    with pytest.raises(BadInputError, match=r"^f.toml: key rate_hz: unknown key$"):
        calibrator_kwargs({"rate_hz": 50.0}, "f.toml")  # the old flat key


# --- the package ------------------------------------------------------------------------------------------------

def test_every_public_name_resolves():
    for name in identification.__all__:
        assert getattr(identification, name) is not None, name
    with pytest.raises(AttributeError):
        identification.toy  # noqa: B018 (the test toy lives in tests/)


def test_no_library_error_names_a_command_line_flag():
    """No string constant in identification/ looks like a flag ("--name")."""
    root = Path(identification.__file__).parent
    found = []
    for path in sorted(root.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and re.match(r"--[a-z]", node.value):
                found.append(f"{path.name}:{node.lineno}: {node.value}")
    assert found == []


def test_fit_to_folder_on_a_bad_input_writes_nothing(tmp_path, runs):
    out = tmp_path / "fit"
    with pytest.raises(BadInputError, match=r"^calibrator: its table must be a workbench.model.ParameterSet"):
        identification.fit_to_folder(runs, _small(), out)  # the toy's table cannot be written as calibrated.toml
    with pytest.raises(BadInputError, match=r"^params: unknown parameter 'nope'"):
        identification.fit_to_folder(runs, Calibrator(params=["nope"]), out)
    assert not out.exists()
