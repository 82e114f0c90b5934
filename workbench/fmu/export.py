"""The calibrated EHSA as an FMI 3.0 model-exchange FMU (CasADi `DaeBuilder.export_fmu`, compiled with gcc).

The FMU holds the model's explicit ODE form: the implicit leakage flow of Eq. 5 is eliminated by the unrolled
Newton iteration the model already has (`EHSAModel.solve_alg_unrolled`, SX, so it can be code-generated), so the
FMU is a plain ODE x' = f(x, u, p) with outputs y = g(x, u, p). Variables of the FMU:

- inputs: the 14 model inputs (`workbench.model.ehsa.INPUTS`) with their SI units and default start values;
- tunable parameters: every parameter of the table (`ParameterSet`), start = the given (calibrated) value, with
  its description, unit, bounds as min/max and, in a per-variable annotation `org.ehsa-workbench.tolerance`,
  the production tolerance (1-sigma), bounds, group and source; the fault severities are among them, so the FMU
  can inject faults;
- continuous states `state.<name>` in SI (nominal = the model's state scale), starting at the model's steady
  state for the given parameters at the default inputs (rod at rest at the command 0);
- outputs: every model output (the bench channels first) with its SI unit, except those that only repeat an
  input; the output `h_leak` (gap including wear) is called `h_leak_effective`, the parameter keeps `h_leak`.

CasADi 3.8's model description is repaired where FMPy's validator finds it invalid (`fix_model_description`):
the local helper variables `__assign__der(x)__` (illegal names under the structured convention) are removed, the
unit definitions the variables need are added (base-unit exponents from pint), and `ModelStructure/
InitialUnknown` is completed. The FMI 3 headers come from the FMPy package (`pip install fmpy`, the `fmu` extra);
nothing is downloaded at run time.
"""

from __future__ import annotations

import hashlib
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from bench_data.errors import BadInputError, ComputationError

#: Name of the generated C model (also the FMU's modelIdentifier and the binary's stem).
MODEL_IDENTIFIER = "ehsa"
#: Prefix of the state variables in the FMU (states share names with outputs: p1, p2, seal_wear).
STATE_PREFIX = "state."
#: Outputs renamed because a parameter has the same name (EHSA B's `b_h_leak` likewise).
OUTPUT_RENAMES = {"h_leak": "h_leak_effective"}
#: Annotation type of the production tolerance of a parameter.
TOLERANCE_ANNOTATION = "org.ehsa-workbench.tolerance"
#: Annotation type of the export settings (top level of the model description).
EXPORT_ANNOTATION = "org.ehsa-workbench.export"
#: Newton iterations unrolled for the leak flow (the model's own default; 6-8 reach machine precision, ehsa.py).
NEWTON_STEPS = 8
_CHDIR_LOCK = threading.Lock()  # DaeBuilder.export_fmu writes into the working directory


@dataclass(frozen=True)
class FmuResult:
    """What `export_fmu` built: the FMU file, its SHA-256, its size in variables and the build times (s)."""

    path: Path
    sha256: str
    platform: str
    n_states: int
    n_inputs: int
    n_outputs: int
    n_parameters: int
    standby: bool
    newton_steps: int
    compiler: str
    times_s: Mapping[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"path": str(self.path), "sha256": self.sha256, "platform": self.platform,
                "n_states": self.n_states, "n_inputs": self.n_inputs, "n_outputs": self.n_outputs,
                "n_parameters": self.n_parameters, "standby": self.standby, "newton_steps": self.newton_steps,
                "compiler": self.compiler, "times_s": dict(self.times_s)}


# ------------------------------------------------------------------------------------------------------------
# Environment: compiler, headers, platform
# ------------------------------------------------------------------------------------------------------------

def find_compiler(compiler: str | None = None) -> str:
    """Path of the C compiler: `compiler` if given, else the environment variable CC if set, else gcc/cc/clang.

    A given `compiler` or CC that is not an executable program is an error (`BadInputError` naming it): the
    FMU is never built with a compiler other than the one asked for."""
    if compiler is not None:
        path = shutil.which(compiler)
        if not path:
            raise BadInputError("compiler", f"C compiler {compiler!r} not found")
        return path
    env = os.environ.get("CC", "").strip()
    if env:
        path = shutil.which(env.split()[0])
        if not path:
            raise BadInputError("CC", f"the C compiler {env!r} named by the environment variable CC is not found")
        return path
    for name in ("gcc", "cc", "clang"):
        if path := shutil.which(name):
            return path
    raise BadInputError("compiler", "no C compiler found (gcc, cc or clang; or set CC)")


def fmi3_include_dir() -> Path:
    """The folder with `fmi3Functions.h`, from the installed FMPy package (`BadInputError` without FMPy)."""
    try:
        import fmpy
    except ImportError:
        raise BadInputError("fmpy", "the FMI 3 headers come from FMPy, which is not installed "
                                    "(pip install 'ehsa-workbench[fmu]')") from None
    folder = Path(fmpy.__file__).resolve().parent / "c-code"
    if not (folder / "fmi3Functions.h").is_file():
        raise BadInputError("fmpy", f"no fmi3Functions.h in {folder}")
    return folder


def platform_tuple() -> str:
    """The FMI 3 platform tuple of this machine, e.g. "x86_64-linux" (the folder under `binaries/`)."""
    machine = platform.machine().lower()
    arch = {"amd64": "x86_64", "x86_64": "x86_64", "arm64": "aarch64", "aarch64": "aarch64"}.get(machine, machine)
    system = {"linux": "linux", "darwin": "darwin", "win32": "windows"}.get(sys.platform, sys.platform)
    return f"{arch}-{system}"


def _shared_suffix() -> str:
    return {"darwin": ".dylib", "win32": ".dll"}.get(sys.platform, ".so")


def sha256_of(path: str | Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


# ------------------------------------------------------------------------------------------------------------
# The DaeBuilder
# ------------------------------------------------------------------------------------------------------------

def fmu_model(standby: bool = False):
    """The model structure the FMU is built from: `ModelConfig(standby, load="bench")`."""
    from workbench.model.ehsa import ModelConfig, build_model

    return build_model(ModelConfig(standby=bool(standby), load="bench"))


def output_names(model) -> list[tuple[str, str]]:
    """(FMU output name, model output name) of the outputs the FMU exposes, in model order."""
    inputs = set(model.input_names)

    def fmu_name(name: str) -> str:
        prefix = "b_" if name.startswith("b_") else ""
        bare = name.removeprefix(prefix)
        return prefix + OUTPUT_RENAMES[bare] if bare in OUTPUT_RENAMES else name

    return [(fmu_name(n), n) for n in model.output_names if n not in inputs]


def explicit_functions(model, newton_steps: int = NEWTON_STEPS):
    """CasADi SX Function (x_SI, u, p) -> (x_SI', y): the ODE form with the leak flow by `newton_steps`
    unrolled Newton iterations, states in SI (x_SI = state_scales * x)."""
    import casadi as ca

    z_star = model.solve_alg_unrolled(int(newton_steps))
    scales = np.asarray(model.state_scales, dtype=float)
    xs = ca.SX.sym("x_si", model.x.numel())
    x_of = xs / scales
    ode = ca.substitute(ca.substitute(model.ode, model.z, z_star) * scales, model.x, x_of)
    y = ca.substitute(ca.substitute(model.y, model.z, z_star), model.x, x_of)
    return ca.Function("ehsa_explicit", [xs, model.u, model.p], [ode, y], ["x", "u", "p"], ["xdot", "y"])


def build_dae(params, *, standby: bool = False, newton_steps: int = NEWTON_STEPS):
    """The `casadi.DaeBuilder` of the FMU for `params` (a ParameterSet), the model it was built from and its
    initial steady state (scaled states, as `EHSAModel.initial_state`)."""
    import casadi as ca

    from workbench.model.ehsa import INPUTS

    model = fmu_model(standby)
    fn = explicit_functions(model, newton_steps)
    x0, _ = model.initial_state(params)
    x0_si = model.to_si(x0)
    dae = ca.DaeBuilder(MODEL_IDENTIFIER)
    X = []
    for name, unit, scale, start in zip(model.state_names, model.state_units, model.state_scales, x0_si,
                                        strict=True):
        X.append(dae.add(STATE_PREFIX + name, {"unit": unit, "nominal": float(scale), "start": float(start),
                                               "description": f"state {name} of the EHSA model (SI)"}))
    U = [dae.add(name, "input", {"unit": unit, "start": float(default)}) for name, unit, default in INPUTS]
    P = []
    for name in params.names:
        spec = params.spec(name)
        P.append(dae.add(name, "parameter", "tunable", {"unit": spec.unit, "start": float(params[name]),
                                                        "description": spec.description}))
    xdot, y = fn(ca.vertcat(*X), ca.vertcat(*U), ca.vertcat(*P))
    for i, xi in enumerate(X):
        dae.eq(dae.der(xi), xdot[i])
    index = {n: i for i, n in enumerate(model.output_names)}
    for fmu_name, name in output_names(model):
        var = dae.add(fmu_name, "output", {"unit": model.output_units[name]})
        dae.eq(var, y[index[name]])
    return dae, model, x0


# ------------------------------------------------------------------------------------------------------------
# The model description fix-up
# ------------------------------------------------------------------------------------------------------------

_PINT_BASE = {"kilogram": "kg", "meter": "m", "second": "s", "ampere": "A", "kelvin": "K", "mole": "mol",
              "candela": "cd", "radian": "rad"}


def base_unit(unit: str) -> dict[str, str]:
    """FMI 3 `BaseUnit` attributes of an SI unit string ("N*m" -> {"kg": "1", "m": "2", "s": "-2"})."""
    from bench_data.units import registry

    if unit in ("", "1", "dimensionless"):
        return {}
    reg = registry()
    q = reg.Quantity(1.0, reg.Unit(unit.replace("^", "**"))).to_base_units()
    attrs = {}
    for pint_name, exponent in q.unit_items():
        if pint_name not in _PINT_BASE:
            raise BadInputError(f"unit {unit!r}", f"base unit {pint_name!r} has no FMI equivalent")
        attrs[_PINT_BASE[pint_name]] = f"{exponent:g}"
    if not np.isclose(q.magnitude, 1.0, rtol=1e-12, atol=0.0):
        attrs["factor"] = repr(float(q.magnitude))
    return attrs


_ORDER_BEFORE_VARIABLES = ("ModelExchange", "CoSimulation", "ScheduledExecution", "UnitDefinitions",
                           "TypeDefinitions", "LogCategories", "DefaultExperiment")


def fix_model_description(xml_text: str, params, *, state_starts: Mapping[str, float] | None = None,
                          export_info: Mapping[str, str] | None = None) -> str:
    """CasADi's modelDescription.xml made valid for FMPy's validator and completed with the workbench's data.

    - local helper variables named `__assign__...__` that nothing in ModelStructure refers to are removed (the
      `__assign__der(x)__` names are illegal under the structured naming convention);
    - `UnitDefinitions` with the SI base-unit exponents of every unit used;
    - the states named in `state_starts` get `initial="exact"` and that start value (CasADi writes them as
      calculated without a start), so an importer can set them;
    - `ModelStructure/InitialUnknown` completed with every output, state derivative and calculated/approximate
      state that is missing (no `dependencies` attribute: depends on everything);
    - the production tolerance of every parameter in a per-variable annotation `TOLERANCE_ANNOTATION`, its
      finite bounds as min/max; a `DefaultExperiment`; the export settings in a top-level annotation.
    """
    root = ET.fromstring(xml_text)
    variables = root.find("ModelVariables")
    structure = root.find("ModelStructure")
    if variables is None or structure is None:
        raise ComputationError("modelDescription.xml from CasADi has no ModelVariables or ModelStructure")
    referenced = {el.get("valueReference") for el in structure}
    for var in list(variables):
        name = var.get("name", "")
        if name.startswith("__assign__") and var.get("causality") in (None, "local") \
                and var.get("valueReference") not in referenced:
            variables.remove(var)

    starts = dict(state_starts or {})
    for var in variables:
        if var.get("name") in starts:
            var.set("initial", "exact")
            var.set("start", repr(float(starts[var.get("name")])))

    # parameters: bounds and tolerances
    for var in variables:
        name = var.get("name")
        if var.get("causality") != "parameter" or name not in params:
            continue
        spec = params.spec(name)
        if np.isfinite(spec.lower):
            var.set("min", repr(float(spec.lower)))
        if np.isfinite(spec.upper):
            var.set("max", repr(float(spec.upper)))
        annotations = ET.Element("Annotations")
        annotation = ET.SubElement(annotations, "Annotation", {"type": TOLERANCE_ANNOTATION})
        ET.SubElement(annotation, "Tolerance", {
            "sigma": repr(float(spec.sigma)), "unit": spec.unit, "engineeringUnit": spec.eng_unit,
            "group": spec.group, "source": spec.source,
            "nominal": repr(float(spec.value)),
        })
        var.insert(0, annotations)

    # units
    units = sorted({v.get("unit") for v in variables if v.get("unit")})
    old = root.find("UnitDefinitions")
    if old is not None:
        root.remove(old)
    unit_defs = ET.Element("UnitDefinitions")
    for unit in units:
        el = ET.SubElement(unit_defs, "Unit", {"name": unit})
        ET.SubElement(el, "BaseUnit", base_unit(unit))
    _insert_before_variables(root, unit_defs, "UnitDefinitions")
    if root.find("DefaultExperiment") is None:
        _insert_before_variables(root, ET.Element("DefaultExperiment", {
            "startTime": "0.0", "stopTime": "1.0", "tolerance": "1e-06"}), "DefaultExperiment")

    # initial unknowns
    by_vr = {v.get("valueReference"): v for v in variables}
    have = {el.get("valueReference") for el in structure.findall("InitialUnknown")}
    wanted = [el.get("valueReference") for el in structure.findall("Output")]
    wanted += [el.get("valueReference") for el in structure.findall("ContinuousStateDerivative")]
    derivatives = {v.get("derivative") for v in variables if v.get("derivative")}
    wanted += [vr for vr, v in by_vr.items()
               if vr in derivatives and v.get("initial") in ("approx", "calculated")]
    for vr in dict.fromkeys(wanted):
        if vr not in have:
            el = ET.Element("InitialUnknown", {"valueReference": vr})
            children = list(structure)
            last = max((i for i, c in enumerate(children) if c.tag in ("Output", "ContinuousStateDerivative",
                                                                       "ClockedState", "InitialUnknown")),
                       default=-1)
            structure.insert(last + 1, el)
            have.add(vr)

    if export_info:
        top = root.find("Annotations")
        if top is None:
            top = ET.SubElement(root, "Annotations")
        annotation = ET.SubElement(top, "Annotation", {"type": EXPORT_ANNOTATION})
        ET.SubElement(annotation, "Export", {k: str(v) for k, v in export_info.items()})
    ET.indent(root, space="    ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _insert_before_variables(root: ET.Element, element: ET.Element, tag: str) -> None:
    rank = _ORDER_BEFORE_VARIABLES.index(tag)
    children = list(root)
    pos = 0
    for i, child in enumerate(children):
        if child.tag in _ORDER_BEFORE_VARIABLES and _ORDER_BEFORE_VARIABLES.index(child.tag) < rank:
            pos = i + 1
    root.insert(pos, element)


# ------------------------------------------------------------------------------------------------------------
# Export
# ------------------------------------------------------------------------------------------------------------

def check_fmu_path(out: str | Path, *, overwrite: bool = False) -> Path:
    """Refuse (`BadInputError` naming `out`) a path that is not a new `.fmu` file (or, with `overwrite`, an
    existing one)."""
    out = Path(out)
    if out.suffix.lower() != ".fmu":
        raise BadInputError("out", f"{str(out)!r} must end in .fmu")
    if out.is_dir() or out.is_symlink():
        raise BadInputError("out", f"{str(out)!r} is a folder or a link; refusing to replace it")
    if out.exists() and not overwrite:
        raise BadInputError("out", f"{str(out)!r} exists (replaced only when overwriting is asked for)")
    parent = next(a for a in out.resolve().parents if a.exists())
    if not parent.is_dir():
        raise BadInputError("out", f"{str(parent)!r} is a file, not a folder to write into")
    return out


def export_fmu(
    params=None,
    out: str | Path = "ehsa.fmu",
    *,
    standby: bool = False,
    newton_steps: int = NEWTON_STEPS,
    overwrite: bool = False,
    compiler: str | None = None,
    opt_level: str = "-O1",
) -> FmuResult:
    """Build the FMI 3.0 model-exchange FMU of the EHSA with parameter values `params` and write it to `out`.

    Parameters
    ----------
    params : ParameterSet, optional
        The (calibrated) parameters: the start values of the FMU's tunable parameters and the initial steady
        state. Default: `ParameterSet.nominal()`.
    out : path
        The `.fmu` file to write (refused if it exists, unless `overwrite`). Written atomically.
    standby : bool
        False: EHSA A alone on the bench mass; True: both units (A and B) on the same load body.
    newton_steps : int
        Unrolled Newton iterations of the implicit leakage flow (`EHSAModel.solve_alg_unrolled`).
    compiler : str, optional
        C compiler; default the environment variable CC, else gcc/cc/clang (`find_compiler`).
    opt_level : str
        Optimisation flag for the compiler.

    Returns
    -------
    FmuResult

    Raises
    ------
    BadInputError
        `out` not a new .fmu path, no compiler, FMPy (the FMI 3 headers) missing, `newton_steps` < 1.
    ComputationError
        The compiler failed, or no steady state exists for `params`.
    """
    from workbench.model.parameters import ParameterSet

    params = ParameterSet.nominal() if params is None else params
    if not isinstance(params, ParameterSet):
        raise BadInputError("params", f"expected a ParameterSet, got {type(params).__name__}")
    if int(newton_steps) < 1:
        raise BadInputError("newton_steps", f"must be at least 1, got {newton_steps}")
    out = check_fmu_path(out, overwrite=overwrite)
    cc = find_compiler(compiler)
    include = fmi3_include_dir()
    times: dict[str, float] = {}

    start = time.perf_counter()
    dae, model, x0 = build_dae(params, standby=standby, newton_steps=newton_steps)
    times["build_dae_s"] = time.perf_counter() - start
    with tempfile.TemporaryDirectory(prefix="ehsa-fmu-") as tmp:
        work = Path(tmp)
        start = time.perf_counter()
        with _CHDIR_LOCK:
            cwd = os.getcwd()
            os.chdir(work)
            try:
                files = dict(dae.export_fmu({"no_warning": True, "with_serialization": False}))
            finally:
                os.chdir(cwd)
        times["export_s"] = time.perf_counter() - start
        md = work / "modelDescription.xml"
        info = {"workbench_model": "ehsa", "standby": str(bool(standby)), "load": "bench",
                "newton_steps": str(int(newton_steps)), "state_prefix": STATE_PREFIX,
                "states_start": "steady state of the given parameters at the default inputs"}
        starts = dict(zip((STATE_PREFIX + n for n in model.state_names), model.to_si(x0), strict=True))
        md.write_text(fix_model_description(md.read_text(encoding="utf-8"), params, state_starts=starts,
                                            export_info=info), encoding="utf-8")
        start = time.perf_counter()
        plat = platform_tuple()
        binary = work / (MODEL_IDENTIFIER + _shared_suffix())
        sources = [work / name for name in files if name.endswith(".c")]
        cmd = [cc, "-shared", "-fPIC", opt_level, "-I", str(include), *map(str, sources), "-o", str(binary), "-lm"]
        try:
            run = subprocess.run(cmd, cwd=work, capture_output=True, text=True, check=False)
        except OSError as err:
            raise ComputationError(f"the C compiler {cc!r} could not be run: {err}") from None
        if run.returncode != 0 or not binary.is_file():
            first = (run.stderr or run.stdout).strip().splitlines()
            raise ComputationError(f"compiling the FMU failed ({cc}): {first[0] if first else 'no output'}")
        times["compile_s"] = time.perf_counter() - start
        files[binary.name] = f"binaries/{plat}/{binary.name}"
        start = time.perf_counter()
        out.parent.mkdir(parents=True, exist_ok=True)
        fd, partial = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".partial", dir=out.parent)
        os.close(fd)
        try:
            with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as archive:
                for local, inside in sorted(files.items(), key=lambda kv: kv[1]):
                    archive.write(work / local, inside.removeprefix("./"))
            os.chmod(partial, 0o644)
            os.replace(partial, out)
        except BaseException:
            Path(partial).unlink(missing_ok=True)
            raise
        times["pack_s"] = time.perf_counter() - start
    times["total_s"] = sum(times.values())
    return FmuResult(path=out, sha256=sha256_of(out), platform=plat, n_states=model.x.numel(),
                     n_inputs=len(model.input_names), n_outputs=len(output_names(model)),
                     n_parameters=len(params), standby=bool(standby), newton_steps=int(newton_steps),
                     compiler=cc, times_s=times)
