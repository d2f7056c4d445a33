"""The C controller on the host: rendering, building, equivalence with the Python
ObserverController inside the Python simulator, the float build, the jet providers, robustness.

Needs only the host C compiler (the README's baseline); builds go to a per-module cache folder.
"""

from __future__ import annotations

import ctypes
import math
import os
import pathlib
import shutil
import subprocess
from dataclasses import replace

import numpy as np
import pytest
import scipy.linalg
from quadpath.control import ObserverController
from quadpath.control.along_path import design as along_path_design
from quadpath.control.c_config import observer_tables
from quadpath.control.c_controller import CController, build_library, controller_source_dir
from quadpath.control.observer import discretize_foh, open_loop_matrices
from quadpath.control.reference import R_MAX
from quadpath.control.tuning import default_gains
from quadpath.derive import render_controller as render_controller_module
from quadpath.derive.curve_printer import emit_curve
from quadpath.derive.render_controller import render_controller
from quadpath.flight.disturbances import ParameterMismatch
from quadpath.flight.plant import Plant
from quadpath.flight.vehicle import crazyflie
from quadpath.paths import Circle, Helix
from quadpath.paths.expression import ExpressionPath
from quadpath.paths.spline import SplinePath
from quadpath.simulate import initial_state, simulate

DT = 0.002
SPEED = 1.0


@pytest.fixture(scope="module", autouse=True)
def _cache(tmp_path_factory):
    old = os.environ.get("QUADPATH_CACHE_DIR")
    os.environ["QUADPATH_CACHE_DIR"] = str(tmp_path_factory.mktemp("qp_cache"))
    yield
    if old is None:
        del os.environ["QUADPATH_CACHE_DIR"]
    else:
        os.environ["QUADPATH_CACHE_DIR"] = old


def helix() -> Helix:
    return Helix(radius=1.5, pitch=2.0, turns=4.0, center=(0.0, 0.0, 1.0))


class Shadow(ObserverController):
    """The Python ObserverController flying in quadpath.simulate with a CController stepped
    on the same measurements; ``drive`` says whose forces reach the plant."""

    def __init__(self, path, *, drive: str = "python", precision: str = "double",
                 provider: str = "callback", inertia_estimate: bool = True, gains=None, **kw) -> None:
        gains = default_gains() if gains is None else gains
        super().__init__(path, crazyflie(), gains, SPEED, DT, inertia_estimate=inertia_estimate, **kw)
        self.c = CController(path, crazyflie(), gains, SPEED, DT, precision=precision,
                             provider=provider, inertia_estimate=inertia_estimate)
        self.drive = drive
        self.records: list[tuple] = []

    def reset(self) -> None:
        super().reset()
        if hasattr(self, "c"):
            self.c.reset()
            self.records = []

    def step(self, t, x, y, z, yaw):
        Fp, sp = super().step(t, x, y, z, yaw)
        Fc, sc = self.c.step(t, x, y, z, yaw)
        self.records.append((np.array(Fp, dtype=float), sp, Fc, sc))
        if self.drive == "c":
            self.F, self.status = tuple(Fc.tolist()), sc
            return self.F, sc
        return Fp, sp


def max_relative_force_gap(records) -> float:
    gap = 0.0
    for Fp, _sp, Fc, _sc in records:
        gap = max(gap, float(np.max(np.abs(Fc - Fp)) / np.max(np.abs(Fp))))
    return gap


class DropoutNoise:
    """Seeded position/yaw noise, and NaN yaw for the calls in [first, last)."""

    def __init__(self, first: int, last: int, position: float = 0.0, seed: int = 1) -> None:
        self.first, self.last, self.position, self.seed = first, last, position, seed
        self.reset()

    def reset(self) -> None:
        self.n = 0
        self.rng = np.random.default_rng(self.seed)

    def __call__(self, x, y, z, yaw):
        k = self.n
        self.n += 1
        nx, ny, nz = self.rng.standard_normal(3) * self.position
        if self.first <= k < self.last:
            yaw = math.nan
        return x + nx, y + ny, z + nz, yaw


# --------------------------------------------------------------------------- rendering
def _manifest():
    import json

    from quadpath.control.c_controller import GENERATED_DIR

    return json.loads((GENERATED_DIR / "manifest.json").read_text())


def test_render_is_deterministic_and_names_bad_input(tmp_path):
    m = _manifest()
    a = render_controller(tmp_path / "a", m)
    b = render_controller(tmp_path / "b", m)
    assert [p.name for p in a] == [p.name for p in b]
    for pa, pb in zip(a, b):
        assert pa.read_bytes() == pb.read_bytes(), pa.name
    model_h = (tmp_path / "a" / "qp_model.h").read_text()
    assert "#define QP_MODEL_DEVIATIONS_YAWREF qp_deviations_yawref" in model_h
    assert "#define QP_MODEL_YAW_REFERENCE 1" in model_h
    plain = {f["name"]: f for f in m["functions"] if not f["name"].endswith("_yawref")}
    render_controller(tmp_path / "f", {**m, "functions": list(plain.values())})
    assert "#define QP_MODEL_YAW_REFERENCE 0" in (tmp_path / "f" / "qp_model.h").read_text()
    # plain C is copied verbatim under the banner
    csrc = pathlib.Path(render_controller_module.__file__).parent / "csrc"
    for f in sorted(csrc.iterdir()):
        text = (tmp_path / "a" / f.name).read_text()
        assert text == f"/* {render_controller_module.BANNER} */\n" + f.read_text(), f.name
    without = [f for f in m["functions"] if f["name"] != "nominal_b"]
    with pytest.raises(ValueError, match="nominal_b"):
        render_controller(tmp_path / "c", {**m, "functions": without})
    broken = [dict(f) for f in m["functions"]]
    for f in broken:
        if f["name"] == "deviations":
            f["inputs"] = f["inputs"][:2]
    with pytest.raises(ValueError, match=r"functions\['deviations'\]\.inputs"):
        render_controller(tmp_path / "d", {**m, "functions": broken})
    with pytest.raises(ValueError, match="variants"):
        render_controller(tmp_path / "e", {**m, "c_variants": {"host": m["c_variants"]["host"]}})


def test_rendered_sources_compile_strictly_in_float_and_double(tmp_path):
    src = controller_source_dir()
    cc = os.environ.get("CC", "cc")
    # float without -fsingle-precision-constant: every literal must already be QP_R(...) float
    for defines, variant in (([], "host"), (["-DQP_SINGLE"], "embedded")):
        for f in ("quadpath_controller.c", "qp_spline.c", "qp_observer_expm.c"):
            cmd = [cc, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic",
                   "-Wdouble-promotion", *defines, f"-I{src}", f"-I{src / variant}", "-c",
                   str(src / f), "-o", str(tmp_path / f"{variant}_{f}.o")]
            proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
            assert proc.returncode == 0, proc.stderr


# --------------------------------------------------------------------------- numerics in C
def _expm_library(precision="double"):
    src = controller_source_dir()
    return ctypes.CDLL(str(build_library(precision, [src / "qp_observer_expm.c"])))


@pytest.mark.parametrize(("k", "dt"), [(20.0, 0.002), (250.0, 0.002), (50.0, 0.01)])
def test_optional_observer_tables_in_c_match_python(k, dt):
    """qp_observer_tables of the optional qp_observer_expm.c (8x8 augmented expm in scaled
    coordinates, step 6; R16: the along-path LQG's model, a 6x6 expm) gives the tables
    quadpath.control.c_config hands to qp_init."""
    kf_s, kc_s, nu_s = along_path_design(dt)
    gains = replace(default_gains(k=k), kf_s=kf_s, kc_s=kc_s, nu_s=nu_s)
    want = observer_tables(gains, dt)
    for precision, tol in (("double", 1e-12), ("float", 2e-5)):
        c = CController(Circle(radius=1.5), crazyflie(), gains, SPEED, dt, precision=precision)
        real, tables = c._real, type(c._observer)
        lib = _expm_library(precision)
        out = tables()
        lib.qp_observer_tables.argtypes = [real, ctypes.POINTER(real), real, ctypes.POINTER(tables)]
        assert lib.qp_observer_tables(k, (real * 5)(*gains.a), dt, ctypes.byref(out)) == 0
        for name, w in want.items():
            got = np.ctypeslib.as_array(getattr(out, name)).astype(float)
            if name == "Gam_s":  # entries from dt^4 / 24 to dt: each to its own scale
                assert np.all(np.abs(got - w) <= tol * np.abs(w)), (precision, name)
            else:
                assert np.max(np.abs(got - w)) <= tol * np.max(np.abs(w)), (precision, name)
        assert lib.qp_observer_tables(-1.0, (real * 5)(*gains.a), dt, ctypes.byref(out)) != 0
    c = CController(Circle(radius=1.5), crazyflie(), gains, SPEED, dt)
    for got, w in zip(c.observer_matrices, discretize_foh(gains.a, k, dt)):
        assert np.array_equal(got, w)  # qp_init keeps exactly what Python computed
    for got, w in zip(c.zero_innovation_matrices, open_loop_matrices(dt)):
        assert np.array_equal(got, w)


def test_qp_init_rejects_tables_that_are_not_finite_or_for_another_dt():
    c = CController(Circle(radius=1.5), crazyflie(), _lqg_gains(), SPEED, DT)
    good = c._observer
    for field, index, value in (("Ad", (2, 3), math.nan), ("Bu", (1,), math.inf), ("tz", (1,), 2 * DT),
                                ("Phi_s", (0, 4), math.inf), ("Gam_s", (3,), math.nan),
                                ("Phi_s", (3, 1), 1e-3)):  # R16: Phi_s upper triangular
        bad = type(good).from_buffer_copy(good)
        np.ctypeslib.as_array(getattr(bad, field))[index] = value
        c._observer = bad
        with pytest.raises(ValueError, match="observer tables"):
            c.reset()
    c._observer = good
    c.reset()


def test_qp_init_rejects_a_bad_along_path_lqg():
    """R16: qp_gains.lqg must be 0 or 1 and, when 1, kf_s and kc_s finite and nu_s positive (QP_EINVAL_GAINS)."""
    c = CController(Circle(radius=1.5), crazyflie(), _lqg_gains(), SPEED, DT)
    good = c._gains
    for field, value in (("lqg", 2), ("kf_s", math.nan), ("kc_s", math.inf), ("nu_s", 0.0), ("nu_s", math.nan)):
        bad = type(good).from_buffer_copy(good)
        if field in ("lqg", "nu_s"):
            setattr(bad, field, value)
        else:
            np.ctypeslib.as_array(getattr(bad, field))[2] = value
        c._gains = bad
        with pytest.raises(ValueError, match="gains"):
            c.reset()
    c._gains = good
    c.reset()


def test_qp_init_takes_a_heading_rate_bound_of_0_as_the_default_and_rejects_a_negative_one():
    """qp_params.max_heading_rate: 0 means QP_R_MAX (an older initialiser without the field), a
    negative or non-finite bound is rejected; the Python side refuses it by name first."""
    path, V = Circle(radius=0.3, center=(0, 0, 1)), 3.0  # the heading rate binds: R_MAX x 0.3 m < V
    c = CController(path, crazyflie(), default_gains(), V, DT)
    assert c.max_heading_rate == R_MAX
    zero = CController(path, crazyflie(), default_gains(), V, DT)
    zero._params.max_heading_rate = 0.0
    zero.reset()
    P = path.jet(0.0)[0]
    for ctrl in (c, zero):
        ctrl.step(0.0, P[0], P[1], P[2], math.pi / 2)
    assert zero._c.v_t == c._c.v_t == pytest.approx(R_MAX * 0.3, rel=1e-12)
    for value in (-1.0, math.nan, math.inf):
        zero._params.max_heading_rate = value
        with pytest.raises(ValueError, match="max_heading_rate"):
            zero.reset()
    with pytest.raises(ValueError, match="max_heading_rate"):
        CController(path, crazyflie(), default_gains(), V, DT, max_heading_rate=0.0)


def test_expm_in_c_matches_scipy():
    lib = _expm_library()
    Mat = (ctypes.c_double * 8) * 8  # QP_AUGMENTED
    rng = np.random.default_rng(3)
    for scale in (1e-3, 0.5, 3.0, 20.0, 200.0):
        for n in (1, 3, 8):
            A = rng.standard_normal((n, n)) * scale / n
            cA, cE = Mat(), Mat()
            for i in range(n):
                for j in range(n):
                    cA[i][j] = A[i, j]
            assert lib.qp_expm(n, cA, cE) == 0
            E = np.array([[cE[i][j] for j in range(n)] for i in range(n)])
            want = scipy.linalg.expm(A)
            assert np.max(np.abs(E - want)) <= 1e-12 * max(1.0, np.max(np.abs(want))) * max(1.0, scale)
    bad = Mat()
    bad[0][0] = math.nan
    assert lib.qp_expm(2, bad, Mat()) != 0


# --------------------------------------------------------------------------- equivalence
def _lqg_gains():
    """The default gains with the along-path LQG at 500 Hz (R16)."""
    kf_s, kc_s, nu_s = along_path_design(DT)
    return replace(default_gains(), kf_s=kf_s, kc_s=kc_s, nu_s=nu_s)


@pytest.mark.parametrize(("drive", "along_path"), [("python", "law"), ("c", "law"), ("c", "lqg")])
def test_double_build_reproduces_python_forces_over_a_flight(drive, along_path):
    """The C controller in double, stepped inside quadpath.simulate, gives the Python
    controller's rotor forces to <= 1e-9 relative over a whole flight (20 s at 500 Hz, 0.5 m
    initial offset, 2 mm measurement noise and a 20 ms NaN dropout); also with the along-path
    channel's LQG beside the law (R16: its own tables, gains and scheduled share)."""
    path = helix()
    gains = _lqg_gains() if along_path == "lqg" else None
    ctrl = Shadow(path, drive=drive, gains=gains)
    # the LQG at its design noise (at 2 mm its innovation monitor leaves the channel to the law)
    noise = DropoutNoise(first=6000, last=6010, position=0.002 if gains is None else 5e-4)
    res = simulate(path, ctrl, 20.0, initial_state(path, offset_e1=0.3, offset_e2=0.4), noise=noise)
    assert len(ctrl.records) == 10001
    statuses = [(sp, sc) for _Fp, sp, _Fc, sc in ctrl.records]
    assert all(sp == sc for sp, sc in statuses)
    assert sum(sp == 1 for sp, _ in statuses) == 10
    gap = max_relative_force_gap(ctrl.records)
    print(f"drive={drive}: max relative force difference C vs Python {gap:.2e}")
    assert gap <= 1e-9
    assert np.max(res["dist"][res["t"] > 10.0]) < 0.2  # a sane flight (noise, dropout)
    if gains is not None:
        assert ctrl.ap_mix == 1.0 and ctrl.c._c.ap_mix == 1.0  # the LQG flew after the dropout again


@pytest.mark.parametrize("precision", ["double", "float"])
def test_inertia_estimate_matches_python_in_both_builds(precision):
    """Step 9b in C (params.inertia_estimate): on a plant with 3x the model's inertia, with a 20 ms
    dropout, the double build gives the Python controller's forces to <= 1e-9
    relative and its beta to the bit; the float build's beta stays within 1.5 % of it (1.05 % measured since
    the rejoin factor R13 slows the start from the 0.3 m offset; 1 % before). beta leaves the fixed window
    (below 0.65; the Python controller drives the plant)."""
    path = helix()
    ctrl = Shadow(path, precision=precision, inertia_estimate=True)
    plant = Plant(ParameterMismatch(inertia=3.0, yaw_inertia=3.0).apply(crazyflie()))
    noise = DropoutNoise(first=4000, last=4010)
    res = simulate(path, ctrl, 12.0, initial_state(path, offset_e1=0.3), plant=plant, noise=noise)
    assert all(sp == sc for _Fp, sp, _Fc, sc in ctrl.records)
    assert 0.25 <= ctrl.inertia.beta < 0.65, ctrl.inertia.beta
    if precision == "double":
        assert max_relative_force_gap(ctrl.records) <= 1e-9
        assert ctrl.c.beta == ctrl.inertia.beta
    else:
        assert abs(ctrl.c.beta - ctrl.inertia.beta) <= 0.015 * ctrl.inertia.beta
    assert res.meta["inertia_estimate"]["beta"] == ctrl.inertia.beta
    assert c_summary_beta(ctrl.c) == ctrl.c.beta


def c_summary_beta(c: CController) -> float:
    return c.gains_summary()["inertia_estimate"]["beta"]


def test_inertia_estimate_off_keeps_beta_at_one_and_is_a_checked_flag():
    """Off: beta stays 1 in C and gains_summary has no estimate; qp_init refuses a
    flag other than 0 or 1 (EINVAL_PARAMS)."""
    path = helix()
    ctrl = Shadow(path, inertia_estimate=False)
    plant = Plant(ParameterMismatch(inertia=1.5, yaw_inertia=1.5).apply(crazyflie()))
    simulate(path, ctrl, 3.0, initial_state(path, offset_e1=0.3), plant=plant)
    assert ctrl.c.beta == 1.0 and "inertia_estimate" not in ctrl.c.gains_summary()
    ctrl.c._params.inertia_estimate = 2
    with pytest.raises(ValueError, match="params"):
        ctrl.c.reset()


def test_c_controller_describes_itself_like_the_python_one():
    """The Controller protocol members of CController (what simulate and the adapters read)."""
    path = helix()
    py = ObserverController(path, crazyflie(), default_gains(), SPEED, DT)
    c = CController(path, crazyflie(), default_gains(), SPEED, DT)
    for name in ("speed", "dt", "g", "l", "limit_forces", "measures"):
        assert getattr(c, name) == getattr(py, name), name
    assert c.path is path and c.vehicle == py.vehicle
    g = default_gains()
    assert c.gains_summary() == py.gains_summary()
    assert c.gains_summary()["gamma"] == list(g.gamma) and c.gains_summary()["N"] == list(g.N)
    x0 = initial_state(path, offset_e1=0.1)
    for k in range(5):
        m = (k * DT, x0[0] + 0.001 * k, x0[1], x0[2], x0[6])
        before = c.extension
        _F, status = c.step(*m)
        py.step(*m)
        assert np.array_equal(c.ext_sample, before) and status == 0
        assert c.initialised and c.s == pytest.approx(py.s, abs=1e-12)
        assert np.allclose(c.ext_sample, py.ext_sample, rtol=1e-9, atol=1e-12)


def test_simulate_flies_the_c_controller_directly():
    """With the Controller protocol, simulate() takes a CController as it is (no wrapper), and
    the C and Python controllers report the same sigma and observer state."""
    protocol = pytest.importorskip("quadpath.control.protocol")
    path = helix()
    x0 = initial_state(path, offset_e1=0.3)
    cc = CController(path, crazyflie(), default_gains(), SPEED, DT)
    py = ObserverController(path, crazyflie(), default_gains(), SPEED, DT)
    assert isinstance(cc, protocol.Controller) and isinstance(cc, protocol.ObserverEstimates)
    c = simulate(path, cc, 4.0, x0)
    p = simulate(path, py, 4.0, x0)
    assert c.meta["controller"] == "CController"
    assert np.max(np.abs(c["dist"] - p["dist"])) <= 1e-9
    assert cc.sigma == pytest.approx(py.sigma, rel=1e-9)
    assert np.allclose(cc.z, py.z, rtol=1e-6, atol=1e-9)


def test_yaw_reference_and_curve_provider_match_python():
    """Remark 2 frame (deviations_yawref, nominal_b_yawref) through the generated C curve."""
    path = ExpressionPath("1.5*cos(s)", "1.5*sin(s)", "1.0 + 0.2*s", (0.0, 18.0),
                          yaw="s + pi/2 + 0.1*sin(s)")
    for provider in ("callback", "curve"):
        ctrl = Shadow(path, provider=provider)
        simulate(path, ctrl, 8.0, initial_state(path, offset_e1=0.3))
        gap = max_relative_force_gap(ctrl.records)
        print(f"yaw reference, {provider}: max relative force difference {gap:.2e}")
        assert gap <= 1e-9
        assert all(sp == sc == 0 for _Fp, sp, _Fc, sc in ctrl.records)


def test_float_build_meets_objective_within_1mm_of_double():
    """The float build (embedded variant) meets objective (5) and its path error stays
    within 1 mm of the double run."""
    path = helix()
    x0 = initial_state(path, offset_e1=0.3, offset_e2=0.4)
    runs = {}
    for precision in ("double", "float"):
        ctrl = Shadow(path, drive="c", precision=precision)
        runs[precision] = simulate(path, ctrl, 20.0, x0)
    d, f = runs["double"], runs["float"]
    after = f["t"] > 10.0
    max_dist = np.max(f["dist"][after])
    max_speed = np.max(np.abs(f["speed_error"][after]))
    max_yaw = np.degrees(np.max(np.abs(f["dyaw"][after])))
    gap = np.max(np.abs(f["dist"] - d["dist"]))
    print(f"float: max dist {max_dist:.2e} m, max |speed error| {max_speed:.2e} m/s, "
          f"max |dyaw| {max_yaw:.2e} deg after 10 s; max |dist_float - dist_double| {gap:.2e} m")
    assert np.max(f["dist"][after]) <= 0.02
    assert np.max(np.abs(f["speed_error"][after])) <= 0.02 * SPEED
    assert np.degrees(np.max(np.abs(f["dyaw"][after]))) <= 1.0
    assert np.max(np.abs(f["dist"] - d["dist"])) <= 1e-3


# --------------------------------------------------------------------------- jet providers
def _jet_call(lib, name, ctx, real=ctypes.c_double):
    fn = getattr(lib, name)
    fn.argtypes = [ctypes.c_void_p, real, ctypes.c_int, ctypes.POINTER(real)]
    fn.restype = ctypes.c_int

    def jet(s, order=5):
        out = (real * 18)()
        rc = fn(ctx, s, order, out)
        return rc, np.array(out[:]).reshape(6, 3)

    return jet


@pytest.mark.parametrize("closed", [False, True])
def test_spline_provider_equals_python_spline(closed):
    pts = [(0, 0, 1), (2, 0.5, 1.2), (3, 2, 1.5), (1.5, 3.5, 1.3), (-0.5, 2.5, 1.1)]
    path = SplinePath(pts, closed=closed)
    c = CController(path, crazyflie(), default_gains(), SPEED, DT, provider="spline")
    jet = _jet_call(c._lib, "qp_spline_jet", c._cpath.ctx)
    a, b = path.s_range
    for s in np.concatenate([np.linspace(a - 2, b + 2, 101), path.breakpoints]):
        rc, got = jet(float(s))
        want = path.jet(float(s))
        assert rc == 0
        assert np.max(np.abs(got - want)) <= 1e-11 * (1 + np.max(np.abs(want))), s
    assert jet(math.nan)[0] != 0
    assert jet(0.5, order=6)[0] != 0


def test_curve_provider_equals_python_expressions(tmp_path):
    path = ExpressionPath("2*cos(s) + 0.1*sqrt(2 + sin(s))", "1.2*sin(s)*exp(0.1*cos(s))",
                          "1.5 + 0.3*atan2(sin(3*s), 2) + 0.05*cos(s)**3", (0.0, 2 * math.pi),
                          closed=True, yaw="s + pi/2 + 0.2*sin(2*s)")
    written = emit_curve(path, tmp_path)
    assert [p.name for p in written] == ["qp_curve.h", "qp_curve.c"]
    for precision in ("double", "float"):
        lib = ctypes.CDLL(str(build_library(precision, [tmp_path / "qp_curve.c"], [tmp_path])))
        real = ctypes.c_float if precision == "float" else ctypes.c_double
        jet = _jet_call(lib, "qp_curve_jet", None, real)
        tol = 1e-12 if precision == "double" else 2e-5
        for s in np.linspace(-7.0, 14.0, 97):
            for order in (1, 2, 5):
                rc, got = jet(float(s), order)
                want = path.jet(float(s))
                assert rc == 0
                n = order + 1
                err = np.max(np.abs(got[:n] - want[:n]))
                assert err <= tol * (1 + np.max(np.abs(want[:n])) + abs(s)), (s, order, err)
        yfn = lib.qp_curve_yaw_jet
        yfn.argtypes = [ctypes.c_void_p, real, ctypes.POINTER(real)]
        out = (real * 5)()
        assert yfn(None, 1.3, out) == 0
        assert np.allclose(out[:], path.yaw_jet(1.3), rtol=tol, atol=tol)


def test_emit_curve_refuses_other_paths(tmp_path):
    with pytest.raises(ValueError, match="parametric"):
        emit_curve(Circle(radius=1.0), tmp_path)
    path = ExpressionPath("cos(s)", "sin(s)", "0", (0.0, 1.0))
    with pytest.raises(ValueError, match="name"):
        emit_curve(path, tmp_path, name="bad name")


# --------------------------------------------------------------------------- robustness
def test_statuses_and_bounded_outputs():
    veh = crazyflie()
    path = helix()
    c = CController(path, veh, default_gains(), SPEED, DT)
    F, st = c.step(0.0, math.nan, 0.0, 1.0, 0.0)
    assert st == 3
    assert np.allclose(F, veh.m * 9.81 / 4)
    x0 = initial_state(path, offset_e1=0.2)
    F, st = c.step(0.0, x0[0], x0[1], x0[2], x0[6])
    assert st == 0
    s, sigma = c.s, c.sigma
    bad = [(math.nan, 0, 1, 0), (0, math.inf, 1, 0), (0, 0, 1, -math.inf), (1e5, 0, 1, 0), (1e300, 1e300, 1e300, 0)]
    for k, m in enumerate(bad, start=1):
        F, st = c.step(DT * k, *m)
        assert st == 1, m
        assert np.all((F >= 0) & (F <= veh.Fmax)), F
        assert abs(c.s_prev - s) < 0.01 and abs(c.sigma - sigma) < 0.01  # dead reckoning: small steps
    t = DT * (len(bad) + 1)
    # the timestamp is not part of validity: a NaN one with a good position is a timestamp fault
    F, st = c.step(math.nan, x0[0], x0[1], x0[2], x0[6])
    assert st == 7
    # a jump far beyond what the estimate allows is rejected by the gate; N_JUMP consistent ones are a
    # persistent jump: re-acquired there with a global search
    statuses = []
    for k in range(25):
        F, st = c.step(t + DT * k, -0.5 * x0[0], -0.5 * x0[1], x0[2], 0.0)
        statuses.append(st)
        assert np.all((F >= 0) & (F <= veh.Fmax))
    assert statuses == [4] * 24 + [5]
    assert abs(c.s - s) > 1.0  # the other side of the helix
    # and the jump back is gated again
    F, st = c.step(t + DT * 25, x0[0], x0[1], x0[2], x0[6])
    assert st == 4


# --------------------------------------------------------------------------- C state hardening
def _state_finite(c: CController) -> bool:
    parts = (c.z, c.extension, c.y_prev, c.bu_prev, c.b0, [c.s_prev, c.sigma])
    return all(np.all(np.isfinite(np.asarray(v, dtype=float))) for v in parts)


def _fly_on_path(c: CController, path, n: int, t0: float = 0.0, s0: float = 0.0) -> list[int]:
    """n samples on the path (tangent heading), moving at SPEED; the statuses."""
    statuses = []
    for k in range(n):
        jet = path.jet(s0 + SPEED * DT * k)
        _F, st = c.step(t0 + DT * k, jet[0, 0], jet[0, 1], jet[0, 2], math.atan2(jet[1, 1], jet[1, 0]))
        statuses.append(st)
    return statuses


class FlakyPath:
    """A path whose jet fails (raises ValueError, as a provider may) while ``failing`` is set."""

    def __init__(self, path) -> None:
        self.inner, self.failing = path, False
        self.s_range, self.closed = path.s_range, path.closed

    def jet(self, s):
        if self.failing:
            raise ValueError("jet unavailable")
        return self.inner.jet(s)


def test_null_arguments_and_a_zeroed_struct_get_a_status_and_zero_forces():
    from quadpath.derive.contract import STATUS_INVALID_ARGUMENT, STATUS_NOT_CONFIGURED

    c = CController(helix(), crazyflie(), default_gains(), SPEED, DT, provider="callback")
    lib, T = c._lib, c._T
    m = T["Measurement"](0.0, 1.5, 0.0, 1.0, 0.0)
    F = (c._real * 4)(1.0, 1.0, 1.0, 1.0)
    assert lib.qp_step(None, ctypes.byref(m), F) == STATUS_INVALID_ARGUMENT
    assert list(F) == [0.0] * 4
    assert lib.qp_step(ctypes.byref(c._c), None, F) == STATUS_INVALID_ARGUMENT
    assert lib.qp_step(ctypes.byref(c._c), ctypes.byref(m), None) == STATUS_INVALID_ARGUMENT
    assert not c.initialised and c.status == 3  # the real struct was not written
    zeroed = T["Controller"]()  # never given to qp_init
    F[:] = [1.0] * 4
    for _ in range(3):
        assert lib.qp_step(ctypes.byref(zeroed), ctypes.byref(m), F) == STATUS_NOT_CONFIGURED
        assert list(F) == [0.0] * 4
    assert bytes(zeroed) == bytes(T["Controller"]())  # not written either
    assert c.step(0.0, 1.5, 0.0, 1.0, math.pi / 2)[1] == 0  # the configured one still flies


@pytest.mark.parametrize("precision", ["double", "float"])
def test_a_failing_jet_during_a_bad_sample_does_not_poison_b0_or_the_observer(precision):
    """Bad sample (NaN yaw) while the provider fails: the frame at s_prev is unavailable, so the
    previous b0 stands; the observer coasts on finite numbers and good samples are accepted again."""
    flaky = FlakyPath(helix())
    c = CController(flaky, crazyflie(), default_gains(), SPEED, DT, precision=precision, provider="callback")
    assert _fly_on_path(c, flaky.inner, 50)[1:] == [0] * 49
    b0 = c.b0
    flaky.failing = True
    for k in range(5):
        F, st = c.step(0.1 + DT * k, math.nan, 0.0, 1.0, 0.0)
        assert st == 1
        assert np.all((F >= 0) & (F <= crazyflie().Fmax))
        assert _state_finite(c), (c.b0, c.z, c.bu_prev)
        assert np.array_equal(c.b0, b0)
    flaky.failing = False
    statuses = _fly_on_path(c, flaky.inner, 50, t0=0.11, s0=0.11 * SPEED)
    assert statuses == [0] * 50
    assert _state_finite(c)


def test_float_timestamp_of_1e38_is_reported_and_does_not_poison():
    from quadpath.derive.contract import STATUS_STATE_RESET

    path = helix()
    c = CController(path, crazyflie(), default_gains(), SPEED, DT, precision="float", provider="callback")
    assert _fly_on_path(c, path, 50)[1:] == [0] * 49
    jet = path.jet(0.1)
    F, st = c.step(1e38, jet[0, 0], jet[0, 1], jet[0, 2], math.atan2(jet[1, 1], jet[1, 0]))
    assert st != 0 or _state_finite(c)
    assert _state_finite(c)
    assert np.all(np.isfinite(F)) and np.all((F >= 0) & (F <= crazyflie().Fmax))
    if st == STATUS_STATE_RESET:
        assert np.allclose(F, crazyflie().m * 9.81 / 4, rtol=1e-6) and not c.initialised
    statuses = _fly_on_path(c, path, 50, t0=0.102, s0=0.102 * SPEED)
    assert statuses[1:] == [0] * 49 and _state_finite(c)


@pytest.mark.parametrize("field", ["z", "ext", "y_prev", "bu_prev", "sigma_acc"])
def test_non_finite_state_is_reported_reset_and_recovered(field):
    from quadpath.derive.contract import STATUS_STATE_RESET

    path = helix()
    veh = crazyflie()
    c = CController(path, veh, default_gains(), SPEED, DT, provider="callback")
    assert _fly_on_path(c, path, 20)[1:] == [0] * 19
    target = getattr(c._c, field)
    if isinstance(target, float):
        setattr(c._c, field, math.inf)
    else:
        np.ctypeslib.as_array(target).reshape(-1)[0] = math.nan
    jet = path.jet(0.04)
    F, st = c.step(0.04, jet[0, 0], jet[0, 1], jet[0, 2], math.atan2(jet[1, 1], jet[1, 0]))
    assert st == STATUS_STATE_RESET
    assert np.allclose(F, veh.m * 9.81 / 4)
    assert not c.initialised and _state_finite(c)
    assert _fly_on_path(c, path, 20, t0=0.042, s0=0.042 * SPEED) == [0] * 20


def test_recovers_after_a_long_dropout_in_closed_loop():
    """0.2 s of NaN measurements at t = 4 s: status 1 meanwhile, forces within [0, Fmax], and
    the objective (5) distance again from t = 15 s. With the zero-innovation chain of integrators
    (step 6) the estimate coasts through the dropout: the path error stays within the objective's
    2 cm from t = 4 s on (0.2 mm here, as in the Python controller)."""
    path = helix()
    ctrl = Shadow(path, drive="c")
    noise = DropoutNoise(first=2000, last=2100)
    res = simulate(path, ctrl, 20.0, initial_state(path, offset_e1=0.3), noise=noise)
    st = res["status"]
    assert np.all(st[2000:2100] == 1) and st[2100] == 5 and np.all(st[2101:] == 0)  # re-acquired after the gap
    F = np.stack([res[f"F{i}"] for i in range(1, 5)])
    assert np.all((F >= 0) & (F <= crazyflie().Fmax))
    after = res["t"] > 15.0
    during = res["t"] >= 4.0
    print(f"dropout: max dist {np.max(res['dist']):.3f} m, from 4 s {np.max(res['dist'][during]):.2e} m, "
          f"after 15 s {np.max(res['dist'][after]):.2e} m")
    assert np.max(res["dist"][during]) < 0.02
    assert np.max(res["dist"][after]) < 0.02
    assert max_relative_force_gap(ctrl.records) <= 1e-9


def test_bad_arguments_raise_value_error():
    path = helix()
    veh, gains = crazyflie(), default_gains()
    with pytest.raises(ValueError, match="precision"):
        CController(path, veh, gains, SPEED, DT, precision="half")
    with pytest.raises(ValueError, match="provider"):
        CController(path, veh, gains, SPEED, DT, provider="spline")
    with pytest.raises(ValueError, match="dt"):
        CController(path, veh, gains, SPEED, 0.0)
    with pytest.raises(ValueError, match="params"):
        CController(path, veh, gains, SPEED, DT, l=1.5)
    with pytest.raises(ValueError, match="speed"):
        CController(path, veh, gains, math.nan, DT)


@pytest.mark.skipif(shutil.which(os.environ.get("CC", "cc")) is None, reason="no host C compiler")
def test_cache_reuses_the_library():
    a = build_library("double")
    b = build_library("double")
    assert a == b and a.is_file()


# --------------------------------------------------------------------------- build lists
FIRMWARE_MAIN = r"""
#include <stdio.h>
#include "quadpath_controller.h"
#include "qp_spline.h"
#include "qp_observer_expm.h"
/* a straight spline segment from (0, 0, 1) to (10, 0, 1) */
static const qp_real brk[2] = {QP_R(0.0), QP_R(10.0)};
static const qp_real coef[6] = {QP_R(0.0), QP_R(0.0), QP_R(1.0), QP_R(1.0), QP_R(0.0), QP_R(0.0)};
int main(void)
{
    qp_spline sp = {1, 1, 0, brk, coef};
    qp_params p = {QP_R(9.81), QP_R(0.5), QP_R(1.2), QP_R(0.113), QP_R(0.0123), QP_R(0.0123),
                   QP_R(0.68), QP_R(9.18), QP_R(0.002), QP_R(1000.0), QP_R(0.0), 0};
    qp_gains g = {{QP_R(16.0), QP_R(32.0), QP_R(24.0), QP_R(8.0)}, QP_R(20.0),
                  {QP_R(5.0), QP_R(10.0), QP_R(10.0), QP_R(5.0), QP_R(1.0)},
                  {QP_R(40.0), QP_R(40.0), QP_R(40.0), QP_R(40.0)}, QP_R(1.0), 0,
                  {QP_R(0.0), QP_R(0.0), QP_R(0.0), QP_R(0.0), QP_R(0.0)},
                  {QP_R(0.0), QP_R(0.0), QP_R(0.0), QP_R(0.0), QP_R(0.0)}, QP_R(0.0)};
    qp_path path = {qp_spline_jet, 0, &sp, QP_R(0.0), QP_R(10.0), 0, 64};
    qp_measurement m = {QP_R(0.0), QP_R(1.0), QP_R(0.2), QP_R(1.0), QP_R(0.0)};
    qp_observer obs;
    qp_controller c;
    qp_real F[4];
    int st;
    if (qp_observer_tables(g.k, g.a, p.dt, &obs) != 0) return 3;
    if (qp_init(&c, &p, &g, &obs, &path) != 0) return 2;
    st = qp_step(&c, &m, F);
    printf("status %d s %.6f F %.6f\n", st, (double)c.s, (double)F[0]);
    return st;
}
"""


def _render_tree(tmp_path):
    from quadpath.control.c_controller import GENERATED_DIR

    m = _manifest()
    out = tmp_path / "generated"
    for variant in ("host", "embedded"):
        shutil.copytree(GENERATED_DIR / variant, out / variant)
    render_controller(out, m)
    (tmp_path / "main.c").write_text(FIRMWARE_MAIN)
    return out


@pytest.mark.parametrize("variant", ["HOST", "EMBEDDED"])
def test_sources_mk_names_everything_a_build_needs(tmp_path, variant):
    if shutil.which("make") is None:
        pytest.skip("make is missing")
    _render_tree(tmp_path)
    (tmp_path / "Makefile").write_text(
        "include generated/sources.mk\n"
        f"app: main.c $(QUADPATH_{variant}_SRCS) $(QUADPATH_OBSERVER_EXPM_SRCS)\n"
        f"\t$(CC) -O0 -Wall -Wextra -Werror $(QUADPATH_{variant}_CFLAGS) main.c $(QUADPATH_{variant}_SRCS)"
        " $(QUADPATH_OBSERVER_EXPM_SRCS) $(QUADPATH_LDFLAGS) -lm -o app\n")
    proc = subprocess.run(["make", "-C", str(tmp_path), "app"], capture_output=True, text=True,
                          check=False)
    assert proc.returncode == 0, proc.stderr
    run = subprocess.run([str(tmp_path / "app")], capture_output=True, text=True, check=False)
    assert run.returncode == 0, run.stdout
    assert "status 0 s 1.000000" in run.stdout


def test_cmake_snippet_builds_both_libraries(tmp_path):
    """Both libraries build under -Wall -Wextra -Werror (the model's waiver is in the snippet)."""
    if shutil.which("cmake") is None:
        pytest.skip("cmake is missing")
    _render_tree(tmp_path)
    (tmp_path / "CMakeLists.txt").write_text(
        "cmake_minimum_required(VERSION 3.13)\nproject(fw C)\nset(CMAKE_C_FLAGS \"-Wall -Wextra -Werror\")\n"
        "include(generated/quadpath_controller.cmake)\n"
        "add_executable(app_host main.c ${QUADPATH_OBSERVER_EXPM_SOURCES})\n"
        "target_link_libraries(app_host PRIVATE quadpath_controller_host)\n"
        "add_executable(app_f32 main.c ${QUADPATH_OBSERVER_EXPM_SOURCES})\n"
        "target_link_libraries(app_f32 PRIVATE quadpath_controller_embedded)\n")
    build = tmp_path / "build"
    for cmd in (["cmake", "-S", str(tmp_path), "-B", str(build)],
                ["cmake", "--build", str(build), "-j", "2"]):
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    for app in ("app_host", "app_f32"):
        run = subprocess.run([str(build / app)], capture_output=True, text=True, check=False)
        assert run.returncode == 0 and "status 0 s 1.000000" in run.stdout, (app, run.stdout)


# --------------------------------------------------------------------------- differential fuzz
@pytest.mark.parametrize("along_path", ["law", "lqg"])
def test_random_measurement_sequences_match_python_step_by_step(along_path):
    """Python and C controllers fed the same sequence of good, noisy, invalid (NaN, Inf, beyond
    pos_limit), off-tube and time-jumping measurements: same status and forces at every step; also
    with the along-path LQG (R16: beside the law's observer through re-acquisitions and blind
    samples, the scheduled mix)."""
    path = helix()
    gains = _lqg_gains() if along_path == "lqg" else default_gains()
    py = ObserverController(path, crazyflie(), gains, SPEED, DT)
    c = CController(path, crazyflie(), gains, SPEED, DT)
    rng = np.random.default_rng(11)
    s, t = 0.3, 0.0
    kinds = {k: 0 for k in ("good", "invalid", "off", "jump")}
    worst = 0.0
    for _ in range(3000):
        r = rng.uniform()
        eta = path.jet(s)[0]
        m = [t, *(eta + rng.normal(0.0, 0.05, 3)), path.yaw_jet(s)[0] if path.has_yaw_reference
             else math.atan2(path.jet(s)[1][1], path.jet(s)[1][0])]
        if r < 0.15:
            kinds["invalid"] += 1
            m[int(rng.integers(0, 5))] = rng.choice([math.nan, math.inf, -math.inf, 1e6])
        elif r < 0.2:
            kinds["off"] += 1
            m[1], m[2] = -0.5 * m[1], -0.5 * m[2]
        elif r < 0.22:
            kinds["jump"] += 1
            t += rng.uniform(-0.5, 2.0)
        else:
            kinds["good"] += 1
        Fp, sp = py.step(*m)
        Fc, sc = c.step(*m)
        assert sp == sc, (m, sp, sc)
        worst = max(worst, float(np.max(np.abs(np.array(Fp) - Fc)) / max(1e-3, np.max(np.abs(Fp)))))
        s += 0.002 * rng.uniform(0.5, 1.5)
        t += DT
    print(f"random sequences: {kinds}, max relative force difference {worst:.2e}")
    assert min(kinds.values()) > 20
    assert worst <= 1e-9
    if along_path == "lqg":
        assert py.ap_mix == c._c.ap_mix and np.array_equal(py._e, np.ctypeslib.as_array(c._c.ap_e))


class _LqgShadow(Shadow):
    """Shadow that also compares the along-path LQG's state, innovation statistic and share at every step."""

    def step(self, t, x, y, z, yaw):
        out = super().step(t, x, y, z, yaw)
        c = self.c._c
        self.lqg_records.append((np.array(self._e), self.ap_nu, self.ap_mix,
                                 np.ctypeslib.as_array(c.ap_e).copy(), float(c.ap_nu), float(c.ap_mix)))
        return out


class _FaultyNoise(DropoutNoise):
    """0.5 mm noise, a dropout of 80 samples (past N_JUMP + 1: dead reckoning's start) from sample 4000, three
    Inf samples at 7000 and a 0.3 m measurement offset from sample 8000 on."""

    def __call__(self, x, y, z, yaw):
        k = self.n
        x, y, z, yaw = super().__call__(x, y, z, yaw)
        if 4000 <= k < 4080:
            x = math.nan
        if 7000 <= k < 7003:
            y = math.inf
        if k >= 8000:
            x = x + 0.3
        return x, y, z, yaw


def test_the_along_path_lqg_is_the_same_in_c_step_by_step_through_faults():
    """R16 twins bit for bit while the LQG flies (0.5 mm, its design noise) and through its degraded
    modes: a dropout past dead reckoning's start, non-finite samples, a persistent 0.3 m offset (a jump,
    re-acquisition and re-sync): ap_e, ap_nu, ap_mix and the forces identical at every step, the share
    at 1 before the faults and back at 1 after them."""
    path = helix()
    ctrl = _LqgShadow(path, drive="python", gains=_lqg_gains())
    ctrl.lqg_records = []
    res = simulate(path, ctrl, 26.0, initial_state(path, offset_e1=0.1, offset_e2=0.1),
                   noise=_FaultyNoise(first=10**9, last=10**9, position=5e-4))
    assert max_relative_force_gap(ctrl.records) == 0.0
    assert all(sp == sc for _Fp, sp, _Fc, sc in ctrl.records)
    for e_p, nu_p, mix_p, e_c, nu_c, mix_c in ctrl.lqg_records:
        assert np.array_equal(e_p, e_c) and nu_p == nu_c and mix_p == mix_c
    mix = np.array([r[2] for r in ctrl.lqg_records])
    statuses = np.array([r[1] for r in ctrl.records])
    assert np.all(mix[3800:4000] == 1.0) and np.all(mix[4000:4080] == 0.0)
    assert np.any(statuses == 5) and mix[-1] == 1.0
    assert np.max(res["dist"][-500:]) < 0.31  # the vehicle flies the biased measurement onto the path: 0.3 m off


def test_codegen_curve_emits_spline_tables(tmp_path):
    pts = [(2.0, 0.0, 1.0), (1.0, 1.7, 1.4), (-1.0, 1.7, 1.8), (-2.0, 0.0, 1.5), (0.5, -1.5, 1.2)]
    path = SplinePath(pts, closed=True)
    emit_curve(path, tmp_path)
    assert "qp_spline_jet" in (tmp_path / "qp_curve.c").read_text()
    lib = ctypes.CDLL(str(build_library("double", [tmp_path / "qp_curve.c"], [tmp_path])))
    jet = _jet_call(lib, "qp_curve_jet", None)
    for s in np.linspace(-3.0, 20.0, 61):
        rc, got = jet(float(s))
        want = path.jet(float(s))
        assert rc == 0 and np.max(np.abs(got - want)) <= 1e-11 * (1 + np.max(np.abs(want)))


def test_blind_mode_r12_matches_python_through_a_1_s_dropout_with_noise():
    """R12 (averaged higher estimates for the dead reckoning, the along-path re-sync after the gap) in
    lockstep: a 1 s NaN dropout with 0.5 mm of measurement noise, C double build vs the Python
    controller's forces to <= 1e-9 relative, the same statuses; the flight comes back to the path."""
    path = helix()
    ctrl = Shadow(path)
    noise = DropoutNoise(first=3000, last=3500, position=0.0005)
    res = simulate(path, ctrl, 12.0, initial_state(path, offset_e1=0.1), noise=noise)
    statuses = [(sp, sc) for _Fp, sp, _Fc, sc in ctrl.records]
    assert all(sp == sc for sp, sc in statuses)
    assert sum(sp == 1 for sp, _ in statuses) == 500
    assert max_relative_force_gap(ctrl.records) <= 1e-9
    assert np.max(res["dist"][res["t"] > 10.0]) < 0.02
