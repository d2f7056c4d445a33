"""The controller contract shared by the Python controller and the C controller.

One source for what both sides must agree on (docs/architecture.md, "Observer-based controller
step"): the status codes of a step, the error codes of ``qp_init``, the dimensions, the Newton,
global-search and Gauss-Legendre constants, and the fields of the C structs. ``make derive`` writes
it into ``generated/manifest.json`` (``contract``) and renders the C header's macros and structs
from there; ``quadpath.control.c_controller`` builds its ctypes mirror from the manifest.

Plain Python data, importable without SymPy or CasADi.
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "CONTROLLER_FUNCTIONS", "DIMENSIONS", "FUNCTION_INPUTS", "GL4_NODES", "GL4_WEIGHTS", "INIT_ERRORS", "MAGIC", "NEWTON_MAX_ITER", "NEWTON_TOL",
    "NEWTON_TOL_SINGLE", "ROBUST", "SEARCH_SAMPLES", "STATUS", "STATUS_BAD_MEASUREMENT", "STATUS_INVALID_ARGUMENT",
    "STATUS_NAMES", "STATUS_NOT_CONFIGURED", "STATUS_NOT_INITIALISED", "STATUS_OK", "STATUS_PROJECTION_FAILED",
    "STATUS_REACQUIRED", "STATUS_REJECTED", "STATUS_STATE_RESET", "STATUS_TIMESTAMP_FAULT", "STRUCTS", "YAW_REFERENCE_INPUT",
    "as_manifest",
]

# Status of one controller step (qp_step's return value, ``QP_<NAME>`` in C).
STATUS_OK = 0
STATUS_BAD_MEASUREMENT = 1
STATUS_PROJECTION_FAILED = 2
STATUS_NOT_INITIALISED = 3
STATUS_REJECTED = 4  # gated: far outside what the estimate allows (zero innovation, like 1)
STATUS_REACQUIRED = 5  # good sample; observer re-initialised (persistent jump, gap) or global re-search
STATUS_STATE_RESET = 6  # non-finite internal state detected: reset, hover forces
STATUS_TIMESTAMP_FAULT = 7  # good sample with a non-finite, frozen, backward or jumped timestamp (not used)
STATUS_INVALID_ARGUMENT = 8  # C only: a NULL argument of qp_step (F_out, when given, zeros; nothing else written)
STATUS_NOT_CONFIGURED = 9  # C only: no successful qp_init on the struct (``magic`` != MAGIC); F_out zeros
STATUS = {"OK": STATUS_OK, "BAD_MEASUREMENT": STATUS_BAD_MEASUREMENT,
          "PROJECTION_FAILED": STATUS_PROJECTION_FAILED, "NOT_INITIALISED": STATUS_NOT_INITIALISED,
          "REJECTED": STATUS_REJECTED, "REACQUIRED": STATUS_REACQUIRED, "STATE_RESET": STATUS_STATE_RESET,
          "TIMESTAMP_FAULT": STATUS_TIMESTAMP_FAULT, "INVALID_ARGUMENT": STATUS_INVALID_ARGUMENT,
          "NOT_CONFIGURED": STATUS_NOT_CONFIGURED}
STATUS_NAMES = {STATUS_OK: "ok", STATUS_BAD_MEASUREMENT: "bad measurement",
                STATUS_PROJECTION_FAILED: "projection failed", STATUS_NOT_INITIALISED: "not initialised",
                STATUS_REJECTED: "rejected sample", STATUS_REACQUIRED: "re-acquired",
                STATUS_STATE_RESET: "state reset", STATUS_TIMESTAMP_FAULT: "timestamp fault",
                STATUS_INVALID_ARGUMENT: "invalid argument", STATUS_NOT_CONFIGURED: "not configured"}
# qp_controller.magic after a successful qp_init ("QPC1"); qp_step refuses any other value.
MAGIC = 0x51504331

# Constants of the robust law (docs/architecture.md "Observer-based controller step"; ``QP_<NAME>``
# in C): name -> (value, meaning).
ROBUST = {
    "OMEGA_R": (1.5, "reference filter (p + OMEGA_R)^3 from rest to the target speed (rad/s)"),
    "TAU_H": (1.0, "time constant of the hover-thrust estimate d_f (s)"),
    "MU_MIN": (0.5, "lower clamp of the hover-thrust ratio mu = d_f / g"),
    "MU_MAX": (2.0, "upper clamp of mu"),
    "SECH2_MIN": (0.5, "floor of sech^2(ubar1 / (l g)) in b0 at the reference flight state"),
    "A_LAT_MARGIN": (0.6, "governor: share of the lateral acceleration the tanh cap allows"),
    "R_MAX": (4.0, "governor: default heading-rate bound V kappa (rad/s), qp_params.max_heading_rate = 0"),
    "LOOK": (1.5, "governor: look-ahead along the path at V* (s)"),
    "GOV_SAMPLES": (32, "governor: look-ahead intervals (GOV_SAMPLES + 1 curvature samples)"),
    "GOV_EVERY": (10, "governor: samples between two evaluations"),
    "GOV_HOLD": (5.0, "governor: a lowered target is held this long (s) before it may rise (7.5 / OMEGA_R)"),
    "REJOIN_D0": (0.1, "rejoin (R13): the reference is driven to the governed target while the cross-track distance is below this (m)"),
    "REJOIN_D1": (1.0, "rejoin: ... and to rest beyond this (m); smoothstep in between"),
    "REJOIN_POLE": (3.0, "cross-track references (R14): e1, e2 are regulated to references that start at the offset and decay as (p + REJOIN_POLE)^4 (rad/s)"),
    "FF_MIN_HORIZONTAL": (0.01, "path feed-forward off where |t_xy|^2 < this (near-vertical tangent, no yaw reference)"),
    "GATE_POS": (0.15, "gate: position jump allowed beyond v_bound times the elapsed samples (m)"),
    "GATE_YAW": (0.3, "gate: yaw jump allowed beyond YAW_RATE_BOUND times the elapsed samples (rad)"),
    "V_BOUND_MIN": (5.0, "gate: v_bound = max(V_BOUND_MIN, V_BOUND_FACTOR V*) (m/s)"),
    "V_BOUND_FACTOR": (3.0, "gate: see V_BOUND_MIN"),
    "YAW_RATE_BOUND": (6.0, "gate: yaw rate bound (rad/s)"),
    "N_JUMP": (25, "consistent rejected samples accepted as a persistent jump (re-acquisition)"),
    "N_GAP": (10, "bad samples after which the next accepted one re-acquires"),
    "N_RESEARCH": (5, "consecutive projection failures before a global re-search"),
    "HOLD_K": (6.0, "control hold after a re-acquisition: floor(HOLD_K / (k dt) + 0.5) samples"),
    "VEL_K": (1.5, "start: the along-path observer's rate from xi~1's mean rate over floor(VEL_K / (k dt) + 0.5) samples"),
    "SYNC_K": (3.0, "start: SYNC_K / k later the reference restarts at the estimated along-path state, feedback on"),
    "BLIND_K": (15.0, "blind mode (R12): time constant BLIND_K / k (0.5 s at k = 30) of the averaged acceleration, jerk and lumped estimates"),
    "CLOCK_TOL": (0.5, "timestamp fault when |t - t_prev - dt| > CLOCK_TOL dt"),
    "BETA_MIN": (0.25, "inertia estimate (step 9b): lower bound of the attitude input gain beta"),
    "BETA_MAX": (2.5, "inertia estimate: upper bound of beta"),
    "TAU_HP": (0.1, "inertia estimate: second-order washout of the regression (s)"),
    "TAU_LP": (0.1, "inertia estimate: third-order low-pass of the regression after the washout (s)"),
    "TAU_W": (10.0, "inertia estimate: exponential window of the least squares (s)"),
    "TAU_B": (0.5, "inertia estimate: low-pass of beta towards the least-squares slope (s)"),
    "X_MIN": (1.0e-2, "inertia estimate: excitation floor of the window ((rad/s^2)^2); below it beta is frozen"),
    "RHO2_MIN": (0.95, "inertia estimate: beta moves up only while the window's squared correlation of Y and phi exceeds it"),
    "RHO2_DOWN": (0.85, "inertia estimate: the correlation gate for a move down (noise and gusts bias the slope up only)"),
    "AP_START": (3.0, "R16: the along-path LQG does not fly before this long after the first sample or a rejoin (s)"),
    "AP_BAND": (0.35, "R16: the along-path LQG only while |beta - 1| <= AP_BAND (the model's inertia holds)"),
    "AP_RAMP": (0.5, "R16: the along-path control moves from the law's to the LQG's over this time (s)"),
    "AP_TAU": (0.5, "R16: the along-path LQG's gust model: the correlation time of the gust acceleration (s)"),
    "AP_DRAG": (0.34, "R16: the along-path LQG's model: linear drag per kg (1/s)"),
    "AP_NU": (2.0, "R16: the LQG only while its mean-square innovation is within AP_NU times the design's (the sensor as designed)"),
    "AP_NU_ON": (1.25, "R16: the LQG's share rises only while its mean-square innovation is within AP_NU_ON times the design's (held up to AP_NU)"),
    "AP_NU_TAU": (1.0, "R16: time constant of the LQG's mean-square innovation (s)"),
}

# Error codes of qp_init (negative, ``QP_<NAME>``): code -> what was rejected.
INIT_ERRORS = {
    "EINVAL_PARAMS": (-1, "params (vehicle, g, l, dt, pos_limit, max_heading_rate, inertia_estimate)"),
    "EINVAL_GAINS": (-2, "gains"),
    "EINVAL_PATH": (-3, "path"),
    "EINVAL_OBSERVER": (-4, "observer tables (not finite, or for another dt)"),
}

# Step 3: Newton on g(s) = (P - eta).eta' stops when |ds| < tol (1 + |s|); single precision
# cannot meet 1e-12, a few float ulps instead.
NEWTON_TOL = 1e-12
NEWTON_TOL_SINGLE = 2e-6
NEWTON_MAX_ITER = 20
# Step 2: samples of the global search over the parameter range.
SEARCH_SAMPLES = 512
# Step 4: 4-point Gauss-Legendre nodes and weights on [-1, 1].
GL4_NODES = (-0.86113631159405257522, -0.33998104358485626480, 0.33998104358485626480, 0.86113631159405257522)
GL4_WEIGHTS = (0.34785484513745385737, 0.65214515486254614263, 0.65214515486254614263, 0.34785484513745385737)

# Generated model functions (derive/functions.py) and their inputs in call order; the
# ``_yawref`` variant of each (the yaw-reference frame, Remark 2) takes YAW_REFERENCE_INPUT last.
# The C controller calls CONTROLLER_FUNCTIONS (with the shapes of their outputs, in order).
FUNCTION_INPUTS = {
    "normal_form": ("x", "sigma", "jet", "params"),
    "normal_form_b": ("x", "sigma", "jet", "params"),
    "normal_form_q": ("x", "sigma", "jet", "params"),
    "nominal_b": ("yaw", "jet", "params"),
    "deviations": ("P", "yaw", "sigma", "jet"),
}
YAW_REFERENCE_INPUT = "yaw_jet"
CONTROLLER_FUNCTIONS = {"deviations": (("CHANNELS",),), "nominal_b": (("CHANNELS", "CHANNELS"),),
                        "normal_form_b": (("CHANNELS", "CHANNELS"),), "normal_form_q": (("CHANNELS",),)}

# Dimensions (``QP_<NAME>`` in C): name -> (value, meaning).
DIMENSIONS = {
    "SPACE": (3, "position (x, y, z)"),
    "STATE": (16, "model state x16 (P, V, angles, body rates, extension) and xi of normal_form"),
    "REFERENCE": (4, "along-path reference sigma* and its first three time derivatives"),
    "CHANNELS": (4, "regulated outputs (sigma, e1, e2, dphi) and inputs v1..v4"),
    "ROTORS": (4, "rotor forces F1..F4"),
    "GAMMA": (4, "gamma = (g1..g4) of p^4 + g4 p^3 + g3 p^2 + g2 p + g1 (eq. 21)"),
    "OBSERVER_ORDER": (5, "observer states per channel: xi^1..xi^4, sigma^ (a1..a5)"),
    "JET_ORDER": (5, "highest path derivative d^k eta / ds^k"),
    "JET": (18, "path jet: jet[3 k + i] = d^k eta_i / ds^k, k = 0..JET_ORDER"),
    "YAW_JET": (5, "yaw-reference jet: yaw_jet[k] = d^k phi_ref / ds^k (Remark 2)"),
    "EXTENSION": (4, "dynamic extension (ubar1, rho1, u2, rho2)"),
    "BLIND": (3, "R12 blind mode: averaged xi^3, xi^4, sigma^ per channel"),
    "LQG": (5, "R16: the along-path LQG's state (y, y', y'', y^(3), d)"),
    "CROSS": (2, "R14 cross-track references: e1, e2"),
    "B0": (16, "b0 (4 x 4), column-major"),
    "MEASUREMENT": (5, "measured (t, x, y, z, yaw)"),
    "GL4": (4, "Gauss-Legendre nodes of the arc increment (step 4)"),
    "MODEL_PARAMS": (2, "model parameters (g, l) of the generated functions"),
    "ATTITUDE": (3, "attitude inputs U1..U3 (yaw, pitch, roll) of the inertia estimate (step 9b)"),
    "REGRESSION": (6, "inertia estimate's regression signals (Y1..Y3, phi1..phi3)"),
    "LOWPASS": (3, "inertia estimate: stages of the regression's low-pass"),
    "AUGMENTED": (8, "augmented first-order-hold system (z, y, delta, bu); leading dimension of qp_lu_solve"),
}

# C structs in declaration order (quadpath_controller.h): name -> fields (name, type, shape, comment). ``type`` is "real"
# (qp_real), "int", a pointer type written as in C, or another struct of this table; ``shape``
# lists DIMENSIONS names (empty for a scalar).
_R = "real"
STRUCTS: dict[str, list[tuple[str, str, tuple[str, ...], str]]] = {
    "qp_path": [
        ("jet", "qp_jet_fn", (), "required"),
        ("yaw_jet", "qp_yaw_jet_fn", (), "NULL: tangent frame; otherwise the yaw-reference frame"),
        ("ctx", "const void *", (), "passed to both callbacks"),
        ("s_min", _R, (), "parameter range searched at the first valid sample"),
        ("s_max", _R, (), ""),
        ("closed", "int", (), "1: periodic with period s_max - s_min (search excludes s_max)"),
        ("n_search", "int", (), "samples of the global search (0: QP_DEFAULT_SEARCH)"),
    ],
    "qp_spline": [
        ("n_pieces", "int", (), "pieces of the piecewise-polynomial path (qp_spline.h)"),
        ("degree", "int", (), "0 .. QP_SPLINE_MAX_DEGREE"),
        ("closed", "int", (), "1: periodic"),
        ("breakpoints", "const qp_real *", (), "n_pieces + 1, increasing"),
        ("coefficients", "const qp_real *", (), "n_pieces * (degree + 1) * QP_SPACE, power basis per piece"),
    ],
    "qp_params": [
        ("g", _R, (), "gravity (m s^-2)"),
        ("l", _R, (), "thrust saturation level l in (0, 1): u1 = l g tanh(ubar1 / (l g))"),
        ("m", _R, (), "vehicle mass (kg); eq. 4: M = diag(1/m, C_rho, l_arm/J0, l_arm/Jpsi)"),
        ("l_arm", _R, (), "arm length (m)"),
        ("J0", _R, (), "roll/pitch inertia (kg m^2)"),
        ("Jpsi", _R, (), "yaw inertia (kg m^2)"),
        ("C_rho", _R, (), "yaw torque coefficient of eq. 4"),
        ("F_max", _R, (), "per-rotor force limit (N); 0 = no limit (forces are then not clipped)"),
        ("dt", _R, (), "sample time (s)"),
        ("pos_limit", _R, (), "a measurement with |(x, y, z)| > pos_limit is rejected (m)"),
        ("max_heading_rate", _R, (), "governor's heading-rate bound V kappa (rad/s); 0 = QP_R_MAX"),
        ("inertia_estimate", "int", (), "1: estimate the attitude input gain beta online (step 9b); 0: beta = 1"),
    ],
    "qp_gains": [
        ("gamma", _R, ("GAMMA",), "(g1, g2, g3, g4) of p^4 + g4 p^3 + g3 p^2 + g2 p + g1 (eq. 21)"),
        ("k", _R, (), "observer gain scale"),
        ("a", _R, ("OBSERVER_ORDER",), "p^5 + a1 p^4 + ... + a5, observer gains k a1, ..., k^5 a5"),
        ("N", _R, ("CHANNELS",), "sat_N(u) = N tanh(u / N) per channel"),
        ("V_star", _R, (), "along-path speed (m/s)"),
        ("lqg", "int", (), "R16: 1: the along-path LQG (kf_s, kc_s) flies beside the law; 0: the paper's law alone"),
        ("kf_s", _R, ("LQG",), "R16: the along-path LQG's Kalman gain (quadpath.control.along_path.design)"),
        ("kc_s", _R, ("LQG",), "R16: its state feedback, u = -kc_s . zeta"),
        ("nu_s", _R, (), "R16: its innovation variance at the design noise (m^2)"),
    ],
    "qp_measurement": [
        ("t", _R, (), "time (s)"),
        ("x", _R, (), "position (m)"),
        ("y", _R, (), ""),
        ("z", _R, (), ""),
        ("yaw", _R, (), "yaw angle (rad)"),
    ],
    "qp_observer": [
        ("Ad", _R, ("OBSERVER_ORDER", "OBSERVER_ORDER"),
         "step 6: z_k = Ad z_{k-1} + By0 y_{k-1} + By1 y_k + Bu bu_{k-1} (first-order hold)"),
        ("By0", _R, ("OBSERVER_ORDER",), ""),
        ("By1", _R, ("OBSERVER_ORDER",), ""),
        ("Bu", _R, ("OBSERVER_ORDER",), ""),
        ("tz", _R, ("OBSERVER_ORDER",),
         "zero innovation: z_k = T z_{k-1} + c bu_{k-1}, T[i][l] = tz[l - i], tz = (1, dt, .., dt^4/24)"),
        ("Phi_s", _R, ("LQG", "LQG"), "R16: the along-path LQG's model over a sample, zeta_k = Phi_s zeta_{k-1} + Gam_s u_{k-1}"),
        ("Gam_s", _R, ("LQG",), ""),
    ],
    "qp_controller": [
        ("magic", "int", (), "MAGIC once qp_init succeeded (qp_step refuses a struct without it)"),
        ("params", "qp_params", (), ""),
        ("gains", "qp_gains", (), ""),
        ("path", "qp_path", (), ""),
        ("observer", "qp_observer", (), "step 6 tables, as given to qp_init"),
        ("initialised", "int", (), ""),
        ("s_prev", _R, (), "closest-point parameter of the last accepted sample"),
        ("sigma_acc", _R, (), "arc length flown since the first valid sample"),
        ("z", _R, ("CHANNELS", "OBSERVER_ORDER"), "observer per channel (sigma, e1, e2, dphi): xi^1..xi^4, sigma^"),
        ("ext", _R, ("EXTENSION",), "dynamic extension (ubar1, rho1, u2, rho2)"),
        ("y_prev", _R, ("CHANNELS",), "xi~1 used by the previous step (its measurement, or its estimate)"),
        ("bu_prev", _R, ("CHANNELS",), "b0 U of the previous step"),
        ("F", _R, ("ROTORS",), "last rotor forces"),
        ("s", _R, (), "diagnostics of the last step: closest-point parameter"),
        ("xi1", _R, ("CHANNELS",), "xi~1"),
        ("U", _R, ("CHANNELS",), "saturated input"),
        ("b0", _R, ("B0",), "b0, column-major"),
        ("status", "int", (), "status of the last step"),
        ("ref", _R, ("REFERENCE",), "feasible along-path reference: sigma* and its first three time derivatives"),
        ("d_f", _R, (), "hover-thrust estimate d_f (m s^-2)"),
        ("v_t", _R, (), "target speed of the governor (m/s)"),
        ("v_ref", _R, (), "target speed the reference was driven to: v_t times the rejoin factor (m/s)"),
        ("gov_left", "int", (), "samples until the next governor evaluation"),
        ("gov_hold", "int", (), "governor evaluations the lowered target v_t is still held"),
        ("P_last", _R, ("SPACE",), "position of the last good sample (gate, bad-sample b0)"),
        ("yaw_last", _R, (), "yaw of the last good sample"),
        ("n_since", "int", (), "samples since the last good one"),
        ("n_rej", "int", (), "consistent gate rejections in a row"),
        ("P_cand", _R, ("SPACE",), "position of the last rejected sample (persistent-jump candidate)"),
        ("has_cand", "int", (), "1: P_cand is set"),
        ("n_fail", "int", (), "consecutive projection failures"),
        ("hold_left", "int", (), "samples of control hold left after a re-acquisition"),
        ("sync_left", "int", (), "samples of the start left (no along-path feedback until the reference restart)"),
        ("y_start", _R, (), "xi~1[0] of the first sample (the start's along-path rate)"),
        ("zb", _R, ("CHANNELS", "BLIND"), "R12: averaged xi^3, xi^4, sigma^ per channel (complementary filter of z, good samples)"),
        ("rc", _R, ("CROSS", "REFERENCE"), "R14: cross-track references of e1, e2 and their first three time derivatives"),
        ("t_prev", _R, (), "last finite timestamp (NaN before one; diagnostics only)"),
        ("beta", _R, (), "attitude input-gain estimate scaling b0's columns 1..3 (step 9b; 1 when off)"),
        ("ie_phi", _R, ("OBSERVER_ORDER", "ATTITUDE"), "step 9b: U1..U3 through the observer's five lags"),
        ("ie_chi", _R, ("OBSERVER_ORDER", "ATTITUDE"), "step 9b: beta U1..U3 through the five lags"),
        ("ie_hp0", _R, ("REGRESSION",), "step 9b: first washout stage of (Y, phi)"),
        ("ie_hp1", _R, ("REGRESSION",), "step 9b: second washout stage"),
        ("ie_lp", _R, ("LOWPASS", "REGRESSION"), "step 9b: the low-pass stages after the washout"),
        ("ie_sxy", _R, (), "step 9b: windowed sum Y phi"),
        ("ie_sxx", _R, (), "step 9b: windowed sum phi phi (excitation)"),
        ("ie_syy", _R, (), "step 9b: windowed sum Y Y (correlation gate)"),
        ("ie_started", "int", (), "step 9b: 1 once the washout is initialised"),
        ("ap_e", _R, ("LQG",), "R16: the along-path LQG's state against z[0]: zeta - (z[0][0..3], 0)"),
        ("ap_nu", _R, (), "R16: the LQG's mean-square innovation (m^2; AP_NU_TAU low-pass, good samples)"),
        ("ap_mix", _R, (), "R16: the LQG's share in the along-path control (0: the law's alone)"),
        ("ap_age", "int", (), "R16: samples since the first sample or the last rejoin, up to AP_START's"),
    ],
}


def as_manifest() -> dict[str, Any]:
    """The contract as JSON-ready data (``generated/manifest.json`` key ``contract``)."""
    return {
        "status": dict(STATUS),
        "status_names": {str(code): name for code, name in STATUS_NAMES.items()},
        "magic": MAGIC,
        "init_errors": {name: {"code": code, "rejected": what} for name, (code, what) in INIT_ERRORS.items()},
        "newton": {"tol": NEWTON_TOL, "tol_single": NEWTON_TOL_SINGLE, "max_iter": NEWTON_MAX_ITER},
        "search_samples": SEARCH_SAMPLES,
        "robust": {name: {"value": value, "doc": doc} for name, (value, doc) in ROBUST.items()},
        "function_inputs": {name: list(inputs) for name, inputs in FUNCTION_INPUTS.items()},
        "yaw_reference_input": YAW_REFERENCE_INPUT,
        "controller_functions": {name: list(shape) for name, shape in CONTROLLER_FUNCTIONS.items()},
        "gl4": {"nodes": list(GL4_NODES), "weights": list(GL4_WEIGHTS)},
        "dimensions": {name: {"value": value, "doc": doc} for name, (value, doc) in DIMENSIONS.items()},
        "struct_order": list(STRUCTS),
        "structs": {name: [{"name": f, "type": t, "shape": list(shape), "doc": doc} for f, t, shape, doc in fields]
                    for name, fields in STRUCTS.items()},
    }
