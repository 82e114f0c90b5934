"""Result folders for the report tests, and the tests of reading them, of summary paths and of requirements.

`fit` and `linearize` do not write folders yet, so these builders write realistic ones through the real
`ResultFolder`, following reports/SCHEMAS.md (the contract those commands are held to).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from bench_data.errors import BadInputError
from reports.folders import load_folder, load_folders
from reports.paths import MISSING_VALUE, parse_path, resolve
from reports.requirements import evaluate, load_requirements
from workbench.results import ResultFolder

CREATED = "1767225600"  # SOURCE_DATE_EPOCH of 2026-01-01T00:00:00Z: manifests get a fixed `created`

#: The shipped sample runs of `bench_data/samples/runs` (one unit: EHSA-A350-P, SN-0042).
SAMPLES = Path(__file__).resolve().parents[1] / "bench_data" / "samples" / "runs"
UNIT = {"part_number": "EHSA-A350-P", "serial_number": "SN-0042"}
#: test id, supply fraction, load fraction, leakage (m^3/s) of the sample runs; T02 and T04 are held out.
RUNS = [("T01-nominal", 1.0, 0.0, 0.0), ("T02-supply90", 0.9, 0.0, 0.0), ("T03-load30", 1.0, 0.3, 0.0),
        ("T04-load60", 1.0, 0.6, 0.0), ("T05-leak", 1.0, 0.0, 5.05e-5), ("T06-step", 0.85, 0.0, 0.0),
        ("T07-waveform", 1.0, 0.0, 5.05e-5)]
HOLDOUT = ("T02-supply90", "T04-load60")


@pytest.fixture(autouse=True)
def _fixed_created(monkeypatch):
    monkeypatch.setenv("SOURCE_DATE_EPOCH", CREATED)


def _line_figure(rf: ResultFolder, name: str, title: str, kind: str = "overlay") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.linspace(0, 2, 400)
    fig, ax = plt.subplots(figsize=(6, 2.6))
    if kind == "bode":
        w = np.logspace(0, 3, 200)
        ax.semilogx(w, 20 * np.log10(1 / np.abs(1 + 1j * w / 60)), label="|G| dB")
        ax.set_xlabel("frequency (rad/s)")
    else:
        measured = 5 * np.sin(2 * np.pi * t)
        ax.plot(t, measured, label="measured")
        ax.plot(t, 0.98 * measured, "--", label="model")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("rod position (mm)")
    ax.set_title(title)
    ax.legend()
    rf.save_figure(fig, name)
    plt.close(fig)


def sample_files() -> list[Path]:
    return sorted(p for p in SAMPLES.iterdir() if p.suffix != ".toml")


def make_bench_inspect(out: Path, files: list[Path] | None = None) -> Path:
    """What `workbench bench inspect --out` is to write: the real inspection of each file (SCHEMAS.md)."""
    from bench_data.inspection import inspect_file

    files = sample_files() if files is None else files
    reports = [inspect_file(p).to_dict() for p in files]
    with ResultFolder(out, command="bench inspect", kind="bench-inspect", inputs=files,
                      config={"files": [str(f) for f in files]}) as rf:
        rf.write_summary({"runs": reports, "valid": all(r["valid"] for r in reports)})
    return out


PARAMS = [
    # name, unit, nominal, estimate, half CI, tolerance half band, identifiable
    ("valve_discharge_coefficient", "-", 0.61, 0.603, 0.004, 0.03, True),
    ("spool_underlap", "m", 5e-6, 5.6e-6, 0.3e-6, 2e-6, True),
    ("bulk_modulus", "Pa", 1.4e9, 1.32e9, 0.04e9, 0.2e9, True),
    ("viscous_friction", "N s/m", 2.0e4, 2.3e4, 0.1e4, 0.5e4, True),
    ("coulomb_friction", "N", 800.0, 760.0, 40.0, 200.0, True),
    ("leak_gap_height", "m", 3e-6, 3.2e-6, 0.2e-6, 1e-6, True),
    ("air_fraction", "-", 0.005, 0.005, None, 0.004, False),
]


def make_fit(out: Path, *, param_out_of_band: bool = False, low_fit: bool = False) -> Path:
    params = []
    for name, unit, nominal, est, half_ci, half_tol, ident in PARAMS:
        if param_out_of_band and name == "viscous_friction":
            est = nominal + 1.4 * half_tol
        params.append({
            "name": name, "unit": unit, "nominal": nominal, "estimate": est if ident else None,
            "ci95_low": est - half_ci if half_ci else None, "ci95_high": est + half_ci if half_ci else None,
            "tolerance_low": nominal - half_tol, "tolerance_high": nominal + half_tol, "identifiable": ident,
        })
    names = [p[0] for p in PARAMS[:-1]]
    n = len(names)
    corr = np.eye(n) + 0.0
    corr[0, 1] = corr[1, 0] = -0.62
    corr[2, 5] = corr[5, 2] = 0.48
    summary = {
        "unit": UNIT,
        "parameters": params,
        "validation": [
            {"run": HOLDOUT[0], "fit": {"rod_position": 97.8, "delta_p": 93.1, "spool_position": 95.2}},
            {"run": HOLDOUT[1], "fit": {"rod_position": 93.4 if low_fit else 96.6, "delta_p": 91.7,
                                        "spool_position": 94.8}},
        ],
        "runs": [{"id": ident, "role": "holdout" if ident in HOLDOUT else "fit",
                  "supply_fraction": s, "load_fraction": ld, "leakage_setting": lk}
                 for ident, s, ld, lk in RUNS],
        "solver": {"name": "ipopt", "status": "Solve_Succeeded", "converged": True, "iterations": 23,
                   "cost": 1.234e-3,
                   "warnings": ["coloured residuals on T03-load30: interval inflation factor 1.8"]},
        "identifiability": {"rank": 6, "n_parameters": 7, "condition_number": 3.1e4},
        "leakage": [{"run": "T05-leak", "estimated_flow_270bar": 3.09 / 60000, "flowmeter": 3.03 / 60000,
                     "leak_coefficient": 1.2e-12}],
        "method": {"estimator": "Gauss-Newton least squares, exact sensitivities", "solver": "ipopt",
                   "integrator": "cvodes", "rtol": 1e-6, "stages": ["servo-valve", "actuator", "closed loop"]},
        "correlation": "correlation.parquet",
        "figures": [{"file": f"overlay_{run}", "caption": f"Held-out run {run}: measured vs calibrated model"}
                    for run in HOLDOUT],
    }
    files = sample_files()
    config = {"params": names, "holdout": list(HOLDOUT), "map": False}
    with ResultFolder(out, command="fit", config=config, inputs=files) as rf:
        rf.write_summary(summary)
        rf.write_table("correlation", {"parameter": names, **{nm: corr[:, j] for j, nm in enumerate(names)}})
        for run in HOLDOUT:
            _line_figure(rf, f"overlay_{run}", f"{run} rod position")
        rf.file("solver.log").write_text("\n".join(f"iter {k:3d}  cost {10 ** (-k / 8):.3e}" for k in range(80)) +
                                          "\nEXIT: Optimal Solution Found.\n", encoding="utf-8")
    return out


def make_linearize(out: Path, *, phase_margin: float = 58.3, gain_inf: bool = False) -> Path:
    leaks = [0.0, 1 / 60000, 2 / 60000, 3 / 60000]
    sweep = []
    for k, leak in enumerate(leaks):
        kc = 2.0e-11 + leak / 2.7e7
        sweep.append({"value": leak, "Kq": 1.9, "Kc": kc, "Kp": 1.9 / kc, "omega_h": 310.0 - 4 * k,
                      "zeta_h": 0.12 + 0.03 * k,
                      "margins": {"gain_db": 14.2 - 0.4 * k, "phase_deg": phase_margin - k},
                      "feature": kc / 1.9 * 1e10})
    summary = {
        "operating_point": {"supply_pressure": 3.45e7, "load_fraction": 0.3, "rod_position": 0.0, "leakage": 0.0,
                            "oil_temperature": 313.15},
        "Kq": 1.9, "Kc": 2.0e-11, "Kp": 9.5e10, "omega_h": 310.0, "zeta_h": 0.12,
        "margins": {"gain_db": "inf" if gain_inf else 14.2, "phase_deg": phase_margin,
                    "gain_crossover_rad_s": 62.0, "phase_crossover_rad_s": 290.0},
        "poles": [{"re": -37.2, "im": 307.8}, {"re": -37.2, "im": -307.8}, {"re": -58.0, "im": 0.0}],
        "sweep_variable": "leakage", "sweep_unit": "m^3/s", "sweep": sweep,
        "figures": [{"file": "bode", "caption": "Bode diagram, command to rod position"}],
    }
    config = {"at": "ps=345 bar, load=30 %", "sweep": "leak=0:3 L/min:4"}
    with ResultFolder(out, command="linearize", config=config) as rf:
        rf.write_summary(summary)
        _line_figure(rf, "bode", "Bode", kind="bode")
    return out


# ------------------------------------------------------------------------------------------------ tests


def test_a_folder_reads_back_its_manifest_and_summary(tmp_path):
    folder = load_folder(make_linearize(tmp_path / "lin"))
    assert folder.kind == "linearize"
    assert folder.summary["Kq"] == 1.9
    assert folder.manifest["created"] == "2026-01-01T00:00:00+00:00"
    assert folder.figure("bode").suffix == ".svg"


@pytest.mark.parametrize("damage, message", [
    (lambda d: (d / "manifest.json").unlink(), "manifest.json: missing (not a result folder?)"),
    (lambda d: (d / "summary.json").unlink(), "summary.json: missing (not a result folder?)"),
    (lambda d: (d / "manifest.json").write_text('{"kind": '),
     "manifest.json: malformed JSON at line 1 column 10: Expecting value"),
    (lambda d: (d / "manifest.json").write_text("[1, 2]"), "manifest.json: expected a JSON object, found list"),
    (lambda d: _edit(d / "manifest.json", lambda m: m.pop("kind")), "manifest.json: key 'kind' missing"),
    (lambda d: _edit(d / "manifest.json", lambda m: m.update(software="x")),
     "manifest.json: key 'software' must be object"),
    (lambda d: _edit(d / "summary.json", lambda m: m.update(kind="fit")),
     "summary.json: kind 'fit' does not match the manifest's 'linearize'"),
])
def test_a_damaged_folder_is_one_clear_error(tmp_path, damage, message):
    folder = make_linearize(tmp_path / "lin")
    damage(folder)
    with pytest.raises(BadInputError) as err:
        load_folder(folder)
    assert str(err.value) == f"{folder}/{message}"


def _edit(path: Path, change) -> None:
    data = json.loads(path.read_text())
    change(data)
    path.write_text(json.dumps(data))


def test_no_folder_and_the_same_folder_twice_are_errors(tmp_path):
    with pytest.raises(BadInputError, match="^RESULT_DIR: no result folder given$"):
        load_folders([])
    lin = make_linearize(tmp_path / "lin")
    with pytest.raises(BadInputError, match="lin: given twice$"):
        load_folders([lin, lin])
    with pytest.raises(BadInputError, match="nope: no such result folder$"):
        load_folders([tmp_path / "nope"])


def test_paths_select_items_and_siblings():
    summary = {"parameters": [{"name": "a", "estimate": 1.0, "identifiable": True, "lo": 0.5},
                              {"name": "b", "estimate": 2.0, "identifiable": False}],
               "validation": [{"run": "T1", "fit": {"rod_position": 96.0}}, {"run": "T2", "fit": {}}]}
    hits = resolve(parse_path("fit:parameters[identifiable=true].estimate", "r"), [("f", summary)])
    assert [(h.label, h.value, h.parent["lo"]) for h in hits] == [("a", 1.0, 0.5)]
    hits = resolve(parse_path("fit:validation[*].fit.rod_position", "r"), [("f", summary)])
    assert [(h.label, h.value) for h in hits] == [("T1", 96.0), ("T2", MISSING_VALUE)]
    assert resolve(parse_path("fit:parameters[-1].name", "r"), [("f", summary)])[0].value == "b"
    assert resolve(parse_path("fit:sweep[*].Kp", "r"), [("f", summary)]) == []  # no list: no items
    assert resolve(parse_path("fit:Kp", "r"), [("f", summary)])[0].value is MISSING_VALUE


@pytest.mark.parametrize("text, message", [
    ("validation[*]", "r: source 'validation[*]' must start with a result kind, e.g. 'fit:'"),
    ("fit:validation[?].x", "r: source 'fit:validation[?].x': bad selector '[?]'"),
    ("fit:a..b", "r: source 'fit:a..b': bad key ''"),
])
def test_bad_paths_are_named(text, message):
    with pytest.raises(BadInputError) as err:
        parse_path(text, "r")
    assert str(err.value) == message


def _results(tmp_path, folders, toml: str | None = None):
    path = None
    if toml is not None:
        path = tmp_path / "req.toml"
        path.write_text(toml)
    req = load_requirements(path) if path else load_requirements()
    return {r.id: r for r in evaluate(req, [load_folder(f) for f in folders])}


def test_default_requirements_pass_fail_and_open(tmp_path):
    fit = make_fit(tmp_path / "fit", param_out_of_band=True)
    lin = make_linearize(tmp_path / "lin", phase_margin=44.0)
    res = _results(tmp_path, [fit, lin])
    assert res["BEN-001"].verdict == "OPEN" and res["BEN-001"].note == "no 'bench-inspect' result folder given"
    assert res["CAL-001"].verdict == "PASS"
    assert res["CAL-001"].value == "96.60 % (T04-load60)" and res["CAL-001"].margin == "+1.60 %"
    cal3 = res["CAL-003"]  # viscous friction at nominal + 1.4 half-bands: 40 % of a half band outside
    assert cal3.verdict == "FAIL"
    assert cal3.value.endswith("(viscous_friction)") and cal3.margin == "−40.0 % of half band"
    assert cal3.limit == "[15000, 25000] N s/m"
    # The minimum phase margin over the operating point and the sweep (44 - 3 = 41 deg) fails 45 deg.
    assert res["LIN-001"].verdict == "FAIL" and res["LIN-001"].value == "41.00 deg (sweep[3])"
    assert res["LIN-002"].verdict == "PASS" and res["LIN-002"].value == "13.00 dB (sweep[3])"


def test_an_infinite_margin_passes_and_a_missing_value_leaves_a_requirement_open(tmp_path):
    lin = make_linearize(tmp_path / "lin", gain_inf=True)
    res = _results(tmp_path, [lin], """
[[requirement]]
id = "GM"
text = "gain margin"
source = "linearize:margins.gain_db"
compare = ">="
limit = 6.0
[[requirement]]
id = "BW"
text = "bandwidth"
source = "linearize:margins.bandwidth_rad_s"
compare = ">="
limit = 20.0
""")
    assert res["GM"].verdict == "PASS" and res["GM"].value == "∞" and res["GM"].margin == "+∞"
    assert res["BW"].verdict == "OPEN" and res["BW"].value == "—"


def test_missing_values_settle_only_what_they_cannot_change(tmp_path):
    """min >= L with a value missing: a failure stands, a pass stays open; min <= L the other way round."""
    fit = make_fit(tmp_path / "fit", low_fit=True)  # T04-load60 rod position 93.4 %
    summary = json.loads((fit / "summary.json").read_text())
    summary["validation"].append({"run": "T09", "fit": {}})
    (fit / "summary.json").write_text(json.dumps(summary))
    toml = "\n".join(
        f'[[requirement]]\nid = "{ident}"\ntext = "t"\nsource = "fit:validation[*].fit.rod_position"\n'
        f'aggregate = "min"\ncompare = "{cmp}"\nlimit = {limit}\n'
        for ident, cmp, limit in (("GE-FAIL", ">=", 95), ("GE-OPEN", ">=", 90), ("LE-PASS", "<=", 94),
                                  ("LE-OPEN", "<=", 90))
    )
    res = _results(tmp_path, [fit], toml)
    assert {k: r.verdict for k, r in res.items()} == {"GE-FAIL": "FAIL", "GE-OPEN": "OPEN", "LE-PASS": "PASS",
                                                      "LE-OPEN": "OPEN"}
    assert res["GE-OPEN"].note == "1 of 3 values not present; min of 3 values"


@pytest.mark.parametrize("toml, message", [
    ("[[requirement]\n", "malformed TOML: "),
    ("", "no [[requirement]] defined"),
    ('[[requirement]]\nid = "X"\ntext = "t"\nsource = "fit:a"\ncompare = "=>"\nlimit = 1\n',
     "requirement 'X' key 'compare': Input should be '>=', '>', '<=', '<', '==' or 'within'"),
    ('[[requirement]]\nid = "X"\ntext = "t"\nsource = "fit:a"\ncompare = ">="\nlimit = 1\ncolour = 2\n',
     "requirement 'X' key 'colour': Extra inputs are not permitted"),
    ('[[requirement]]\nid = "X"\ntext = "t"\nsource = "fit:a"\ncompare = "within"\n',
     "requirement 'X': 'within' needs limit = [low, high] or band = [low_field, high_field]"),
    ('[[requirement]]\nid = "X"\ntext = "t"\nsource = "a.b"\ncompare = ">="\nlimit = 1\n',
     "requirement 'X': source 'a.b' must start with a result kind, e.g. 'fit:'"),
    ('[[requirement]]\nid = "X"\ntext = "t"\nsource = "fit:a"\ncompare = ">="\nlimit = 1\n' * 2,
     "requirement id 'X' defined twice"),
])
def test_a_bad_requirements_file_is_one_clear_error(tmp_path, toml, message):
    path = tmp_path / "req.toml"
    path.write_text(toml)
    with pytest.raises(BadInputError) as err:
        load_requirements(path)
    assert str(err.value).startswith(f"{path}: {message}")
    assert "\n" not in str(err.value)


def test_the_shipped_default_requirements_load():
    req = load_requirements()
    assert [s.id for s in req.specs] == ["BEN-001", "CAL-001", "CAL-002", "CAL-003", "LIN-001", "LIN-002"]
    assert math.isclose(req.specs[1].limit, 95.0)
