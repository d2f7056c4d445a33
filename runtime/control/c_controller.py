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
import math
import os
import pathlib
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from typing import Any

import numpy as np
from quadpath import generated as _generated
from quadpath.flight.vehicle import G, Vehicle

__all__ = [
    "STATUS_NAMES",
    "CController",
    "build_library",
    "controller_source_dir",
]

STATUS_NAMES = {0: "ok", 1: "bad measurement", 2: "projection failed", 3: "not initialised"}

GENERATED_DIR = pathlib.Path(_generated.__file__).resolve().parent
"""The quadpath.generated package folder (generated/ in a source checkout)."""

STRICT_FLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic")
# CasADi's generated code only fails the strict set on unused parameters (peers.md).
GENERATED_FLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Wno-unused-parameter")
VARIANT_DIRS = {"double": ("host", "quadpath_model.c"), "float": ("embedded", "quadpath_model_f32.c")}


def _cache_root() -> pathlib.Path:
    root = os.environ.get("QUADPATH_CACHE_DIR")
    base = pathlib.Path(root) if root else pathlib.Path.home() / ".cache" / "quadpath"
    return base / "c_controller"


def controller_source_dir() -> pathlib.Path:
    """Folder with the rendered controller (``quadpath_controller.c`` ...) and the generated model.

    ``generated/`` when ``make derive`` has rendered the controller there; otherwise the
    templates are rendered (from ``generated/manifest.json``) into the cache, beside copies of
    the generated model sources.
    """
    if (GENERATED_DIR / "quadpath_controller.c").is_file():
        return GENERATED_DIR
    manifest_file = GENERATED_DIR / "manifest.json"
    if not manifest_file.is_file():
        raise ValueError(f"generated/manifest.json not found in {GENERATED_DIR}: run `make derive`")
    from quadpath.derive.render_controller import TEMPLATE_DIR, render_controller

    manifest = json.loads(manifest_file.read_text(encoding="utf-8"))
    digest = hashlib.sha256(manifest_file.read_bytes())
    for template in sorted(TEMPLATE_DIR.glob("*.jinja")):
        digest.update(template.read_bytes())
    target = _cache_root() / f"rendered-{digest.hexdigest()[:16]}"
    if not (target / "quadpath_controller.c").is_file():
        tmp = pathlib.Path(tempfile.mkdtemp(prefix="render-", dir=_mkdir(_cache_root())))
        for variant in ("host", "embedded"):
            shutil.copytree(GENERATED_DIR / variant, tmp / variant)
        render_controller(tmp, manifest["functions"], manifest.get("c_variants"))
        _publish(tmp, target)
    return target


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
    if precision not in VARIANT_DIRS:
        raise ValueError(f"precision: expected 'double' or 'float', got {precision!r}")
    cc = os.environ.get("CC", "cc")
    src = controller_source_dir()
    variant_dir, model_c = VARIANT_DIRS[precision]
    own = [src / "quadpath_controller.c", src / "qp_spline.c", *map(pathlib.Path, extra_sources)]
    model = src / variant_dir / model_c
    defines = ("-DQP_SINGLE",) if precision == "float" else ()
    # CasADi prints double literals ("2."); gcc can make them float (peers.md); clang cannot
    model_defines = (*defines, "-fsingle-precision-constant") if precision == "float" and _is_gcc(cc) else defines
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


def _structs(real: Any) -> dict[str, Any]:
    """ctypes mirrors of the structs in quadpath_controller.h for one real type."""
    jet_fn = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, real, ctypes.c_int, ctypes.POINTER(real))
    yaw_fn = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, real, ctypes.POINTER(real))

    class Params(ctypes.Structure):
        _fields_ = [(n, real) for n in
                    ("g", "l", "m", "l_arm", "J0", "Jpsi", "C_rho", "F_max", "dt", "pos_limit")]

    class Gains(ctypes.Structure):
        _fields_ = [("gamma", real * 4), ("k", real), ("a", real * 5), ("N", real * 4),
                    ("V_star", real)]

    class PathStruct(ctypes.Structure):
        _fields_ = [("jet", ctypes.c_void_p), ("yaw_jet", ctypes.c_void_p), ("ctx", ctypes.c_void_p),
                    ("s_min", real), ("s_max", real), ("closed", ctypes.c_int),
                    ("n_search", ctypes.c_int)]

    class Measurement(ctypes.Structure):
        _fields_ = [(n, real) for n in ("t", "x", "y", "z", "yaw")]

    class Controller(ctypes.Structure):
        _fields_ = [("params", Params), ("gains", Gains), ("path", PathStruct),
                    ("Ad", real * 25), ("By0", real * 5), ("By1", real * 5), ("Bu", real * 5),
                    ("tz", real * 5),
                    ("initialised", ctypes.c_int), ("s_prev", real), ("sigma_acc", real),
                    ("t0", real), ("z", real * 20), ("ext", real * 4), ("y_prev", real * 4),
                    ("bu_prev", real * 4), ("F", real * 4),
                    ("s", real), ("xi1", real * 4), ("U", real * 4), ("b0", real * 16),
                    ("status", ctypes.c_int)]

    class Spline(ctypes.Structure):
        _fields_ = [("n_pieces", ctypes.c_int), ("degree", ctypes.c_int), ("closed", ctypes.c_int),
                    ("breakpoints", ctypes.POINTER(real)), ("coefficients", ctypes.POINTER(real))]

    return {"jet_fn": jet_fn, "yaw_fn": yaw_fn, "Params": Params, "Gains": Gains,
            "Path": PathStruct, "Measurement": Measurement, "Controller": Controller,
            "Spline": Spline}


def _finite(name: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a finite number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name}: expected a finite number, got {value!r}")
    return v


class CController:
    """The C observer-based controller (``qp_init`` / ``qp_step``) behind a Python object.

    Args:
        path: a quadpath Path (``jet``, ``s_range``, ``closed``, optional ``yaw_jet``).
        vehicle: the controller's model of the vehicle (mixing, Statement 2; ``Fmax`` clips).
        gains: ``quadpath.control.tuning.Gains`` (gamma, a, k, N).
        speed: V*, the along-path speed (m/s).
        dt: sample time (s).
        g, l: gravity and the thrust saturation level of ``u1 = l g tanh(ubar1 / (l g))``.
        pos_limit: measurements farther than this from the origin are rejected (m).
        limit_forces: clip the output to [0, vehicle.Fmax] (when the vehicle has Fmax).
        precision: ``"double"`` (host variant) or ``"float"`` (embedded variant on the host).
        provider: ``"auto"``, ``"callback"``, ``"spline"`` or ``"curve"`` (module docstring).
        search_samples: samples of the first-sample global search (step 2).
        observer_matrices: ``None`` keeps the first-order-hold matrices qp_init computes in C
            (8x8 augmented expm, Pade 13 with scaling and squaring, scaled coordinates);
            ``"python"`` installs ``quadpath.control.observer.discretize_foh``'s (what the Python
            controller uses); or an explicit ``(Ad, By0, By1, Bu)``.
        extra_sources, extra_include_dirs: more C linked into the library (e.g. the flight
            engine of ``quadpath.flight.engine``, which calls ``qp_step`` itself).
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
        l: float = 0.5,
        pos_limit: float = 1.0e4,
        limit_forces: bool = True,
        precision: str = "double",
        provider: str = "auto",
        search_samples: int = 512,
        observer_matrices: Any = None,
        extra_sources: Sequence[pathlib.Path] = (),
        extra_include_dirs: Sequence[pathlib.Path] = (),
    ) -> None:
        if precision not in VARIANT_DIRS:
            raise ValueError(f"precision: expected 'double' or 'float', got {precision!r}")
        if provider not in ("auto", "callback", "spline", "curve"):
            raise ValueError(f"provider: expected auto, callback, spline or curve, got {provider!r}")
        if not isinstance(vehicle, Vehicle):
            raise ValueError(f"vehicle: expected a quadpath.flight.vehicle.Vehicle, got {type(vehicle)}")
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
        T = _structs(self._real)
        self._T = T

        extra_sources = [pathlib.Path(f) for f in extra_sources]
        extra_includes = [pathlib.Path(d) for d in extra_include_dirs]
        if provider == "curve":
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
                                ctypes.POINTER(T["Gains"]), ctypes.POINTER(T["Path"])]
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

        params = T["Params"](
            _finite("g", g), _finite("l", l), vehicle.m, vehicle.l_arm, vehicle.J0, vehicle.Jpsi,
            vehicle.C_rho, vehicle.Fmax if (limit_forces and vehicle.Fmax is not None) else 0.0,
            _finite("dt", dt),
            float(pos_limit),
        )
        cg = T["Gains"]((self._real * 4)(*gains.gamma), float(gains.k), (self._real * 5)(*gains.a),
                        (self._real * 4)(*gains.N), _finite("speed", speed))
        self._params, self._gains = params, cg
        self._c = T["Controller"]()
        self._meas = T["Measurement"]()
        self._F = (self._real * 4)()
        self._observer_matrices = observer_matrices
        self.reset()

    def reset(self) -> None:
        """Back to the uninitialised state (qp_init again; status 3 until the first valid sample)."""
        rc = self._lib.qp_init(ctypes.byref(self._c), ctypes.byref(self._params),
                               ctypes.byref(self._gains), ctypes.byref(self._cpath))
        if rc != 0:
            what = {-1: "params (vehicle, g, l, dt, pos_limit)", -2: "gains", -3: "path",
                    -4: "observer discretization (k, a, dt)"}.get(rc, "arguments")
            raise ValueError(f"{what}: rejected by qp_init (code {rc})")
        if self._observer_matrices is not None:
            self.set_observer_matrices(self._observer_matrices)

    def set_observer_matrices(self, matrices: Any) -> None:
        """Install ``(Ad (5, 5), By0 (5,), By1 (5,), Bu (5,))`` of the step-6 observer
        ``z_k = Ad z_{k-1} + By0 y_{k-1} + By1 y_k + Bu bu_{k-1}``, or ``"python"`` for
        :func:`quadpath.control.observer.discretize_foh`'s."""
        if isinstance(matrices, str):
            if matrices != "python":
                raise ValueError(
                    f"observer_matrices: expected 'python' or (Ad, By0, By1, Bu), got {matrices!r}")
            from quadpath.control.observer import discretize_foh

            g = self._gains
            matrices = discretize_foh(tuple(g.a), float(g.k), float(self._params.dt))
        try:
            Ad, By0, By1, Bu = (np.asarray(m, dtype=float) for m in matrices)
        except (TypeError, ValueError):
            raise ValueError("observer_matrices: expected (Ad (5, 5), By0 (5,), By1 (5,), Bu (5,))") from None
        if Ad.shape != (5, 5) or By0.shape != (5,) or By1.shape != (5,) or Bu.shape != (5,):
            raise ValueError(f"observer_matrices: expected shapes (5, 5), (5,), (5,), (5,), got "
                             f"{Ad.shape}, {By0.shape}, {By1.shape}, {Bu.shape}")
        R = self._real
        cAd = ((R * 5) * 5)(*[(R * 5)(*row) for row in Ad.tolist()])
        rc = self._lib.qp_set_observer_matrices(ctypes.byref(self._c), cAd, (R * 5)(*By0.tolist()),
                                                (R * 5)(*By1.tolist()), (R * 5)(*Bu.tolist()))
        if rc != 0:
            raise ValueError("observer_matrices: entries must be finite")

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
        ptr = ctypes.POINTER(self._real)
        spline = T["Spline"](coef.shape[0], coef.shape[1] - 1, int(bool(path.closed)),
                             brk.ctypes.data_as(ptr), coef.ctypes.data_as(ptr))
        self._lib.qp_spline_check.argtypes = [ctypes.POINTER(T["Spline"])]
        if self._lib.qp_spline_check(ctypes.byref(spline)) != 0:
            raise ValueError("path: the spline table is not usable (sizes, increasing breakpoints)")
        self._keep += [brk, coef, spline]
        cpath.jet = ctypes.cast(self._lib.qp_spline_jet, ctypes.c_void_p)
        cpath.ctx = ctypes.cast(ctypes.byref(spline), ctypes.c_void_p)

    def step(self, t: float, x: float, y: float, z: float, yaw: float) -> tuple[np.ndarray, int]:
        """One controller sample: the rotor forces F1..F4 (N) and the status code."""
        m = self._meas
        m.t, m.x, m.y, m.z, m.yaw = t, x, y, z, yaw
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
        """(Ad (5, 5), By0 (5,), By1 (5,), Bu (5,)) in use (computed by qp_init unless installed)."""
        c = self._c
        return (np.array(c.Ad[:], dtype=float).reshape(5, 5), np.array(c.By0[:], dtype=float),
                np.array(c.By1[:], dtype=float), np.array(c.Bu[:], dtype=float))

    @property
    def zero_innovation_matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """(T (5, 5), c (5,)) of the bad-sample propagation ``z_k = T z_{k-1} + c bu_{k-1}``."""
        tz = np.array(self._c.tz[:], dtype=float)
        T = np.zeros((5, 5))
        for i in range(5):
            for j in range(i, 5):
                T[i, j] = tz[j - i]
        return T, np.array([tz[4], tz[3], tz[2], tz[1], 0.0])
