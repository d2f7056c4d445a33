"""The C controller (``generated/quadpath_controller.c``) called from Python through ctypes.

``CController(path, vehicle, gains, speed, dt)`` compiles the controller with the host C
compiler (``$CC``, default ``cc``) into a cache folder (``$QUADPATH_CACHE_DIR``, default
``~/.cache/quadpath/c_controller``; one shared library per source hash and flags), then
``step(t, x, y, z, yaw) -> (F (4,), status)`` runs one ``qp_step`` (docs/architecture.md,
"Observer-based controller step"; status 0 ok, 1 bad measurement, 2 projection failed, 3 not
initialised).

``precision="double"`` links the host generated variant (casadi_real double);
``precision="float"`` links the embedded variant (float, int indices, float math) compiled for
the host, i.e. the arithmetic of the Cortex-M4F build.

The path reaches C through one of the jet providers:

- ``"callback"``: the Python ``path.jet(s)`` (and ``path.yaw_jet(s)``) through a ctypes callback;
  any quadpath Path, the same numbers as the Python controller sees;
- ``"spline"``: the C piecewise-polynomial provider (``qp_spline.c``) from the table of a
  ``quadpath.paths.spline.SplinePath`` (``breakpoints``, ``coefficients``);
- ``"curve"``: the C code of ``quadpath.derive.curve_printer.emit_curve`` for an ``ExpressionPath``,
  compiled into the library.

``"auto"`` picks ``"spline"`` or ``"curve"`` when the path allows it, else ``"callback"``. A
designer yaw reference comes from the curve code (``"curve"``) or from ``path.yaw_jet``.
"""

from __future__ import annotations

import ctypes
import hashlib
import json
import os
import pathlib
import shutil
import subprocess
import tempfile
import weakref
from collections.abc import Sequence
from typing import Any

import numpy as np
from quadpath import generated as _generated
from quadpath.control.c_config import controller_config
from quadpath.derive.contract import SEARCH_SAMPLES
from quadpath.flight.vehicle import G, Vehicle

__all__ = [
    "CController",
    "build_library",
    "controller_source_dir",
]

GENERATED_DIR = pathlib.Path(_generated.__file__).resolve().parent
"""The quadpath.generated package folder (generated/ in a source checkout)."""

STRICT_FLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic")
# CasADi's generated code only fails the strict set on unused parameters (its work-array arguments).
GENERATED_FLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Wno-unused-parameter")
PRECISIONS = ("double", "float")


def _cache_root() -> pathlib.Path:
    root = os.environ.get("QUADPATH_CACHE_DIR")
    base = pathlib.Path(root) if root else pathlib.Path.home() / ".cache" / "quadpath"
    return base / "c_controller"


def controller_source_dir() -> pathlib.Path:
    """Folder with the rendered controller (``quadpath_controller.c`` ...) and the generated model
    (``generated/``, written by ``make derive`` and shipped with the package)."""
    if not (GENERATED_DIR / "quadpath_controller.c").is_file():
        raise ValueError(f"generated/quadpath_controller.c not found in {GENERATED_DIR}: run `make derive`")
    return GENERATED_DIR


def _mkdir(p: pathlib.Path) -> pathlib.Path:
    p.mkdir(parents=True, exist_ok=True)
    return p


def _publish(tmp: pathlib.Path, target: pathlib.Path) -> None:
    """Move a finished build folder into place (another process may have won the race)."""
    try:
        tmp.rename(target)
    except OSError:
        shutil.rmtree(tmp, ignore_errors=True)
        if not target.exists():
            raise


def build_library(
    precision: str = "double",
    extra_sources: Sequence[pathlib.Path] = (),
    extra_include_dirs: Sequence[pathlib.Path] = (),
    extra_flags: Sequence[str] = (),
) -> pathlib.Path:
    """Compile the controller, the spline provider, the generated model variant and
    ``extra_sources`` (e.g. an emitted curve) into a shared library; returns its path (cached)."""
    if precision not in PRECISIONS:
        raise ValueError(f"precision: expected 'double' or 'float', got {precision!r}")
    cc = os.environ.get("CC", "cc")
    src = controller_source_dir()
    variant = next(v for v in _manifest()["c_variants"].values() if v["casadi_real"] == precision)
    model_file = next(pathlib.PurePosixPath(f) for f in variant["files"] if f.endswith(".c"))
    variant_dir, model_c = str(model_file.parent), model_file.name
    own = [src / "quadpath_controller.c", src / "qp_spline.c", *map(pathlib.Path, extra_sources)]
    model = src / variant_dir / model_c
    defines = tuple(f"-D{d}" for d in variant["defines"])
    # the model's options (-fsingle-precision-constant for CasADi's double literals) are gcc's; clang has none
    model_defines = (*defines, *variant["options"]) if _is_gcc(cc) else defines
    includes = [f"-I{src}", f"-I{src / variant_dir}", *(f"-I{d}" for d in extra_include_dirs)]
    headers = sorted(src.glob("*.h")) + sorted((src / variant_dir).glob("*.h"))
    for d in extra_include_dirs:
        headers += sorted(pathlib.Path(d).glob("*.h"))
    digest = hashlib.sha256(json.dumps([cc, precision, list(extra_flags), list(defines)]).encode())
    for f in [*own, model, *headers]:
        digest.update(f.name.encode())
        digest.update(f.read_bytes())
    target = _cache_root() / f"lib-{precision}-{digest.hexdigest()[:16]}"
    lib = target / "libquadpath_controller.so"
    if lib.is_file():
        return lib
    objects = [_compile_cached(cc, [*STRICT_FLAGS, "-fPIC", *defines, *includes, *extra_flags], f,
                               headers) for f in own]
    # the model only sees its own variant folder, so its object is shared by every library
    objects.append(_compile_cached(
        cc, [*GENERATED_FLAGS, "-fPIC", *model_defines, f"-I{src / variant_dir}", *extra_flags], model,
        sorted((src / variant_dir).glob("*.h"))))
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="build-", dir=_mkdir(_cache_root())))
    _run([cc, "-shared", *extra_flags, "-o", str(tmp / lib.name), *map(str, objects), "-lm"])
    _publish(tmp, target)
    return lib


def _is_gcc(cc: str) -> bool:
    proc = subprocess.run([cc, "--version"], capture_output=True, text=True, check=False)
    return proc.returncode == 0 and "Free Software Foundation" in proc.stdout and "clang" not in proc.stdout


def _compile_cached(cc: str, flags: list[str], source: pathlib.Path,
                    headers: Sequence[pathlib.Path]) -> pathlib.Path:
    """Compile one source to an object in the cache (reused across libraries, e.g. the model);
    the key covers the compiler, the flags, the source and the headers it may include."""
    digest = hashlib.sha256(json.dumps([cc, flags]).encode())
    digest.update(source.read_bytes())
    for f in headers:
        digest.update(f.name.encode())
        digest.update(f.read_bytes())
    target = _cache_root() / "objects" / f"{source.stem}-{digest.hexdigest()[:16]}"
    obj = target / f"{source.stem}.o"
    if obj.is_file():
        return obj
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="obj-", dir=_mkdir(_cache_root() / "objects")))
    _run([cc, *flags, "-c", str(source), "-o", str(tmp / obj.name)])
    _publish(tmp, target)
    return obj


def _run(cmd: list[str]) -> None:
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"C build failed: {' '.join(cmd)}\n{proc.stdout}{proc.stderr}")


def _manifest() -> dict[str, Any]:
    path = GENERATED_DIR / "manifest.json"
    if not path.is_file():
        raise ValueError(f"generated/manifest.json not found in {GENERATED_DIR}: run `make derive`")
    return json.loads(path.read_text(encoding="utf-8"))


def _structs(real: Any, contract: dict[str, Any]) -> dict[str, Any]:
    """ctypes mirrors of the structs of quadpath_controller.h for one real type, built from the
    manifest's ``contract`` (the same field table the C header is rendered from)."""
    jet_fn = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, real, ctypes.c_int, ctypes.POINTER(real))
    yaw_fn = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, real, ctypes.POINTER(real))
    dims = {name: d["value"] for name, d in contract["dimensions"].items()}
    types: dict[str, Any] = {"real": real, "int": ctypes.c_int}
    for name in contract["struct_order"]:
        fields = []
        for f in contract["structs"][name]:
            ctype = types.get(f["type"], ctypes.c_void_p)  # callbacks and pointers: c_void_p
            for d in reversed(f["shape"]):
                ctype = ctype * dims[d]
            fields.append((f["name"], ctype))
        types[name] = type(name, (ctypes.Structure,), {"_fields_": fields})

    return {"jet_fn": jet_fn, "yaw_fn": yaw_fn, "Params": types["qp_params"], "Gains": types["qp_gains"],
            "Path": types["qp_path"], "Measurement": types["qp_measurement"],
            "Observer": types["qp_observer"], "Controller": types["qp_controller"], "Spline": types["qp_spline"]}


_CURVES: weakref.WeakKeyDictionary[Any, pathlib.Path] = weakref.WeakKeyDictionary()


def _emitted_curve(path: Any) -> pathlib.Path:
    """The cache folder holding ``path``'s emitted C jet (qp_curve.c/.h), named by the hash of its
    text; printed once per path object (the SymPy printing is the slow part)."""
    try:
        stable = _CURVES.get(path)
    except TypeError:
        stable = None
    if stable is not None and stable.is_dir():
        return stable
    from quadpath.derive.curve_printer import emit_curve

    curve_dir = pathlib.Path(tempfile.mkdtemp(prefix="curve-", dir=_mkdir(_cache_root())))
    try:
        emit_curve(path, curve_dir)
        text = (curve_dir / "qp_curve.c").read_text() + (curve_dir / "qp_curve.h").read_text()
        stable = _cache_root() / f"curve-{hashlib.sha256(text.encode()).hexdigest()[:16]}"
        _publish(curve_dir, stable) if not stable.exists() else shutil.rmtree(curve_dir)
    except BaseException:
        shutil.rmtree(curve_dir, ignore_errors=True)
        raise
    try:
        _CURVES[path] = stable
    except TypeError:
        pass
    return stable


def _fill(struct: Any, values: dict[str, Any]) -> Any:
    """Set the fields of a ctypes struct from a field -> value dict (arrays of any shape)."""
    for name, value in values.items():
        current = getattr(struct, name)
        if isinstance(current, ctypes.Array):
            view = np.ctypeslib.as_array(current)
            view[...] = np.asarray(value, dtype=float).reshape(view.shape)
        else:
            setattr(struct, name, value)
    return struct


class CController:
    """The C observer-based controller (``qp_init`` / ``qp_step``) behind a Python object.

    Args:
        path: a quadpath Path (``jet``, ``s_range``, ``closed``, optional ``yaw_jet``).
        vehicle: the controller's model of the vehicle (mixing, Statement 2; ``Fmax`` clips).
        gains: ``quadpath.control.tuning.Gains`` (gamma, a, k, N).
        speed: V*, the along-path speed (m/s).
        dt: sample time (s).
        g, l: gravity and the thrust saturation level of ``u1 = l g tanh(ubar1 / (l g))`` (None: from the
            vehicle's thrust/weight, :func:`quadpath.control.input_gain.default_level`, as the Python law).
        pos_limit: measurements farther than this from the origin are rejected (m).
        limit_forces: clip the output to [0, vehicle.Fmax] (when the vehicle has Fmax).
        precision: ``"double"`` (host variant) or ``"float"`` (embedded variant on the host).
        provider: ``"auto"``, ``"callback"``, ``"spline"`` or ``"curve"`` (module docstring).
        search_samples: samples of the first-sample global search (step 2).
        max_heading_rate: the governor's heading-rate bound (rad/s; None: ``R_MAX``), as the Python law.
        extra_sources, extra_include_dirs: more C linked into the library (e.g. the flight
            engine of ``quadpath.flight.engine``, which calls ``qp_step`` itself).
        inertia_estimate: ``params.inertia_estimate`` (step 9b, as the Python law's argument).

    qp_init receives the observer tables of :func:`quadpath.control.c_config.observer_tables`,
    the numbers the Python controller uses.
    """

    def __init__(
        self,
        path: Any,
        vehicle: Vehicle,
        gains: Any,
        speed: float,
        dt: float,
        *,
        g: float = G,
        l: float | None = None,
        pos_limit: float = 1.0e4,
        limit_forces: bool = True,
        precision: str = "double",
        provider: str = "auto",
        search_samples: int = SEARCH_SAMPLES,
        max_heading_rate: float | None = None,
        extra_sources: Sequence[pathlib.Path] = (),
        extra_include_dirs: Sequence[pathlib.Path] = (),
        inertia_estimate: bool = True,
    ) -> None:
        if precision not in PRECISIONS:
            raise ValueError(f"precision: expected 'double' or 'float', got {precision!r}")
        if provider not in ("auto", "callback", "spline", "curve"):
            raise ValueError(f"provider: expected auto, callback, spline or curve, got {provider!r}")
        for attr in ("jet", "s_range", "closed"):
            if not hasattr(path, attr):
                raise ValueError(f"path: expected a quadpath Path (missing {attr!r}), got {type(path)}")
        is_spline = hasattr(path, "breakpoints") and hasattr(path, "coefficients")
        is_curve = hasattr(path, "jet_expressions")
        if provider == "auto":
            provider = "spline" if is_spline else "curve" if is_curve else "callback"
        if provider == "spline" and not is_spline:
            raise ValueError("provider: 'spline' needs a SplinePath (breakpoints, coefficients)")
        if provider == "curve" and not is_curve:
            raise ValueError("provider: 'curve' needs an ExpressionPath (jet_expressions)")
        self.path = path
        self.provider = provider
        self.precision = precision
        self._real = ctypes.c_float if precision == "float" else ctypes.c_double
        self._np_real = np.float32 if precision == "float" else np.float64
        contract = _manifest()["contract"]
        T = _structs(self._real, contract)
        self._T = T

        extra_sources = [pathlib.Path(f) for f in extra_sources]
        extra_includes = [pathlib.Path(d) for d in extra_include_dirs]
        if provider == "curve":
            stable = _emitted_curve(path)
            extra_sources.append(stable / "qp_curve.c")
            extra_includes.append(stable)
        self.library_path = build_library(precision, extra_sources, extra_includes)
        lib = ctypes.CDLL(str(self.library_path))
        self._lib = lib
        if lib.qp_real_size() != ctypes.sizeof(self._real):
            raise RuntimeError("C controller: qp_real size differs from the requested precision")
        lib.qp_controller_size.restype = ctypes.c_ulong
        if lib.qp_controller_size() != ctypes.sizeof(T["Controller"]):
            raise RuntimeError("C controller: struct layout differs from the ctypes mirror")
        lib.qp_init.argtypes = [ctypes.POINTER(T["Controller"]), ctypes.POINTER(T["Params"]),
                                ctypes.POINTER(T["Gains"]), ctypes.POINTER(T["Observer"]),
                                ctypes.POINTER(T["Path"])]
        lib.qp_step.argtypes = [ctypes.POINTER(T["Controller"]), ctypes.POINTER(T["Measurement"]),
                                ctypes.POINTER(self._real)]

        if int(search_samples) < 2:
            raise ValueError(f"search_samples: expected an integer >= 2, got {search_samples!r}")
        s_min, s_max = (float(v) for v in path.s_range)
        cpath = T["Path"](None, None, None, s_min, s_max, int(bool(path.closed)), int(search_samples))
        self._keep: list[Any] = []
        has_yaw = bool(getattr(path, "has_yaw_reference", False))
        if provider == "callback" or (provider == "spline" and has_yaw):
            self._install_callbacks(cpath, jet=provider == "callback", yaw=has_yaw)
        if provider == "spline":
            self._install_spline(cpath)
        if provider == "curve":
            cpath.jet = ctypes.cast(lib.qp_curve_jet, ctypes.c_void_p)
            if has_yaw:
                cpath.yaw_jet = ctypes.cast(lib.qp_curve_yaw_jet, ctypes.c_void_p)
        self._cpath = cpath

        if l is None and isinstance(vehicle, Vehicle):
            from quadpath.control.input_gain import default_level

            l = default_level(vehicle, float(g))
        config = controller_config(vehicle, gains, speed, dt, g=g, l=l, pos_limit=pos_limit,
                                   limit_forces=limit_forces, max_heading_rate=max_heading_rate,
                                   inertia_estimate=inertia_estimate)
        # the Controller protocol's description of the controller (quadpath.control.protocol)
        self.vehicle, self.gains = vehicle, gains
        self.speed, self.dt = config["qp_gains"]["V_star"], config["qp_params"]["dt"]
        self.g, self.l = config["qp_params"]["g"], config["qp_params"]["l"]
        self.limit_forces, self.pos_limit = bool(limit_forces), config["qp_params"]["pos_limit"]
        self.search_samples = int(search_samples)
        self.max_heading_rate = config["qp_params"]["max_heading_rate"]
        self.inertia_estimate = bool(inertia_estimate)
        self._params, self._gains, self._observer = (_fill(T[key](), config[name]) for key, name in (
            ("Params", "qp_params"), ("Gains", "qp_gains"), ("Observer", "qp_observer")))
        self._init_errors = list(contract["init_errors"].values())
        self._c = T["Controller"]()
        self._meas = T["Measurement"]()
        self._F = (self._real * 4)()
        self.reset()

    def reset(self) -> None:
        """Back to the uninitialised state (qp_init again; status 3 until the first valid sample)."""
        rc = self._lib.qp_init(ctypes.byref(self._c), ctypes.byref(self._params), ctypes.byref(self._gains),
                               ctypes.byref(self._observer), ctypes.byref(self._cpath))
        if rc != 0:
            what = {e["code"]: e["rejected"] for e in self._init_errors}.get(rc, "arguments")
            raise ValueError(f"{what}: rejected by qp_init (code {rc})")
        self._ext_sample = tuple(self._c.ext)

    def gains_summary(self) -> dict[str, Any]:
        """The gains as JSON-ready data (the Controller protocol; as the Python observer law's)."""
        g = self.gains
        from quadpath.control.reference import lateral_acceleration_bound

        out = {"gamma": [float(v) for v in g.gamma], "k": float(g.k), "a": [float(v) for v in g.a],
               "N": [float(v) for v in g.N],
               "along_path": {"design": "lqg" if g.lqg else "law", "mix": float(self._c.ap_mix)},
               "governor": {"a_lat": lateral_acceleration_bound(self.g, self.l),
                                                          "max_heading_rate": self.max_heading_rate}}
        if self.inertia_estimate:
            from quadpath.control.input_gain import BETA_MAX, BETA_MIN

            out["inertia_estimate"] = {"beta": self.beta, "beta_range": [BETA_MIN, BETA_MAX]}
        return out

    def _install_callbacks(self, cpath: Any, jet: bool, yaw: bool) -> None:
        T, path = self._T, self.path

        def jet_cb(_ctx: Any, s: float, order: int, out: Any) -> int:
            try:
                values = np.asarray(path.jet(float(s)), dtype=float).reshape(-1)
            except (ValueError, ArithmeticError):
                return 1
            n = 3 * (int(order) + 1)
            for i in range(n):
                out[i] = values[i]
            return 0

        def yaw_cb(_ctx: Any, s: float, out: Any) -> int:
            try:
                values = np.asarray(path.yaw_jet(float(s)), dtype=float).reshape(-1)
            except (ValueError, ArithmeticError):
                return 1
            for i in range(5):
                out[i] = values[i]
            return 0

        if jet:
            f = T["jet_fn"](jet_cb)
            self._keep.append(f)
            cpath.jet = ctypes.cast(f, ctypes.c_void_p)
        if yaw:
            fy = T["yaw_fn"](yaw_cb)
            self._keep.append(fy)
            cpath.yaw_jet = ctypes.cast(fy, ctypes.c_void_p)

    def _install_spline(self, cpath: Any) -> None:
        T, path = self._T, self.path
        brk = np.ascontiguousarray(path.breakpoints, dtype=self._np_real)
        coef = np.ascontiguousarray(path.coefficients, dtype=self._np_real)  # (m, degree + 1, 3)
        if coef.ndim != 3 or coef.shape[2] != 3 or brk.shape != (coef.shape[0] + 1,):
            raise ValueError(f"path.coefficients: expected (m, degree + 1, 3) with m + 1 breakpoints, "
                             f"got {coef.shape} and {brk.shape}")
        spline = T["Spline"](coef.shape[0], coef.shape[1] - 1, int(bool(path.closed)), brk.ctypes.data,
                             coef.ctypes.data)
        self._lib.qp_spline_check.argtypes = [ctypes.POINTER(T["Spline"])]
        if self._lib.qp_spline_check(ctypes.byref(spline)) != 0:
            raise ValueError("path: the spline table is not usable (sizes, increasing breakpoints)")
        self._keep += [brk, coef, spline]
        cpath.jet = ctypes.cast(self._lib.qp_spline_jet, ctypes.c_void_p)
        cpath.ctx = ctypes.cast(ctypes.byref(spline), ctypes.c_void_p)

    measures = "position_yaw"
    """What ``step`` takes (the Controller protocol): time, position and yaw."""

    def step(self, t: float, x: float, y: float, z: float, yaw: float) -> tuple[np.ndarray, int]:
        """One controller sample: the rotor forces F1..F4 (N) and the status code."""
        m = self._meas
        m.t, m.x, m.y, m.z, m.yaw = t, x, y, z, yaw
        self._ext_sample = tuple(self._c.ext)  # the extension the forces of this step come from (step 8)
        status = self._lib.qp_step(ctypes.byref(self._c), ctypes.byref(m), self._F)
        return np.array(self._F[:], dtype=float), int(status)

    def __call__(self, t: float, x: float, y: float, z: float, yaw: float) -> tuple[np.ndarray, int]:
        return self.step(t, x, y, z, yaw)

    # state of the last step, as numpy arrays (copies)
    @property
    def status(self) -> int:
        return int(self._c.status)

    @property
    def initialised(self) -> bool:
        return bool(self._c.initialised)

    @property
    def s_prev(self) -> float:
        """Closest-point parameter of the last accepted sample (the Newton warm start)."""
        return float(self._c.s_prev)

    @property
    def s(self) -> float:
        """Closest-point parameter used in the last step."""
        return float(self._c.s)

    @property
    def sigma(self) -> float:
        """Arc length flown since the first valid sample (sigma_acc)."""
        return float(self._c.sigma_acc)

    @property
    def z(self) -> np.ndarray:
        """Observer state (4, 5): per channel xi^1..xi^4 and sigma^."""
        return np.array(self._c.z[:], dtype=float).reshape(4, 5)

    @property
    def ref(self) -> np.ndarray:
        """Along-path reference (sigma*, sigma*', sigma*'', sigma*'''), advanced to the next sample (step 9)."""
        return np.array(self._c.ref[:], dtype=float)

    @property
    def v_t(self) -> float:
        """Governed target speed of the last step (m/s)."""
        return float(self._c.v_t)

    @property
    def v_ref(self) -> float:
        """Target speed the reference was driven to in the last step: v_t times the rejoin factor (m/s)."""
        return float(self._c.v_ref)

    @property
    def ext_sample(self) -> np.ndarray:
        """(ubar1, rho1, u2, rho2) the last returned forces came from: the extension before step 9's update."""
        return np.array(self._ext_sample, dtype=float)

    @property
    def extension(self) -> np.ndarray:
        """(ubar1, rho1, u2, rho2)."""
        return np.array(self._c.ext[:], dtype=float)

    @property
    def xi1(self) -> np.ndarray:
        """xi~1 used in the last step (the innovation input)."""
        return np.array(self._c.xi1[:], dtype=float)

    @property
    def U(self) -> np.ndarray:
        """Saturated input (v1..v4) of the last step."""
        return np.array(self._c.U[:], dtype=float)

    @property
    def beta(self) -> float:
        """The attitude input-gain estimate of step 9b (1 unless ``inertia_estimate``)."""
        return float(self._c.beta)

    @property
    def b0(self) -> np.ndarray:
        """b0 (4, 4) of the last step."""
        return np.array(self._c.b0[:], dtype=float).reshape(4, 4, order="F")

    @property
    def y_prev(self) -> np.ndarray:
        """xi~1 of the last step, the start of the next step's measurement ramp (step 6)."""
        return np.array(self._c.y_prev[:], dtype=float)

    @property
    def bu_prev(self) -> np.ndarray:
        """b0 U of the last step, held over the next sample (step 6)."""
        return np.array(self._c.bu_prev[:], dtype=float)

    @property
    def observer_matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(Ad (5, 5), By0 (5,), By1 (5,), Bu (5,)) in use (as given to qp_init)."""
        ob = self._c.observer
        return tuple(np.ctypeslib.as_array(getattr(ob, n)).astype(float) for n in ("Ad", "By0", "By1", "Bu"))

    @property
    def zero_innovation_matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """(T (5, 5), c (5,)) of the bad-sample propagation ``z_k = T z_{k-1} + c bu_{k-1}``."""
        tz = np.array(self._c.observer.tz[:], dtype=float)
        T = np.zeros((5, 5))
        for i in range(5):
            for j in range(i, 5):
                T[i, j] = tz[j - i]
        return T, np.array([tz[4], tz[3], tz[2], tz[1], 0.0])
