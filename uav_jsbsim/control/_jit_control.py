"""Compiled kernels of the DI and DI + MPC controller ticks (``path="jit"`` of RateDI / RateMPC).

One call per tick does, member by member, what the float path
(:meth:`~uav_jsbsim.control.di.SurfaceLoop._front_floats`, ``RateDI._step_floats``,
``RateMPC.step``) does: the airspeed PI (:meth:`~uav_jsbsim.control.airspeed.AirspeedPI.step_floats`),
the latency prediction (one Euler step of the onboard model, :mod:`uav_jsbsim.model._jit_twin`),
the MPC's unconstrained closed form with its constraint check
(:meth:`~uav_jsbsim.control.mpc.IntegratorMPC.solve`), the integral action, and the
dynamic inversion ``delta = G^-1 (v - F)`` with the surface saturation
(:meth:`~uav_jsbsim.control.onboard.OnboardModel.invert_floats`). Every operation is
the Python code's, in its order, so the results are its bits.

Two steps of the Python code are library calls whose summation order is not numpy's
own: the 3x3 solves (numpy's batched LAPACK ``dgesv``) and the MPC's batched matrix
product (BLAS ``dgemm``, or ``dgemv`` for one member). numpy ships OpenBLAS; the kernels
repeat what its x86-64 Haswell/Zen kernels do for these sizes, read from the OpenBLAS
sources (``lapack/getf2/getf2_k.c``, ``driver/level2/trsv_[LU].c``,
``kernel/x86_64/dgemm_kernel_4x8_haswell.S``, ``kernel/x86_64/dgemv_t_4.c`` with its
Haswell micro-kernel) and checked bit for bit against numpy on this machine:

* the solve: LU with partial pivoting (first largest magnitude), the column below a
  pivot scaled by the pivot's reciprocal, then the unit-lower and upper triangular
  solves, without fused multiply-adds;
* the product: each element a sequence of fused multiply-adds over k, except that
  the last of an odd number of horizon rows, for members in OpenBLAS's blocks of four,
  sums k in four interleaved accumulators (``KERNEL4x1``); one member goes through
  ``dgemv``, whose blocked four- and two-lane sums :func:`_gemv_row` repeats.

Another BLAS (or OpenBLAS's kernels for another CPU, e.g. AVX-512) may round these
differently in the last bit: the tests compare to :data:`uav_jsbsim._jit.RTOL`. The
kernels leave to numpy what they cannot reproduce: a 3x3 solve with a non-finite entry or a
zero or subnormal pivot (:data:`SOLVE_NUMPY`: the caller inverts with numpy, which also raises
numpy's error for a singular matrix), and plans that violate a constraint
(:data:`PLAN_VIOLATED`: the caller runs the QP in Python, then :func:`invert_tick`). Sizes
where OpenBLAS would split the product across threads or its K blocks are not taken to the
kernels at all (:func:`mpc_supported`).
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from uav_jsbsim._jit import ENABLED, kernel
from uav_jsbsim.model._jit_twin import U_HI0, U_LO0, basis_row, density, derivatives_row

__all__ = [
    "DONE",
    "PLAN_VIOLATED",
    "SOLVE_NUMPY",
    "closed_form_rows",
    "invert_tick",
    "mpc_supported",
    "rate_di_tick",
    "rate_mpc_tick",
    "solve_rows",
]

#: The first 16 hex digits of the SHA-256 of ``uav_jsbsim/model/_jit_twin.py``, whose functions the
#: kernels here compile in. numba's on-disk cache checks only the file a kernel is defined in, so an
#: edit of ``_jit_twin.py`` alone would leave stale kernels cached: change this line with it (which
#: invalidates them; ``tests/test_jit_control.py`` fails until it matches).
TWIN_SOURCE_SHA256 = "bbaa831850068a8b"

#: Tick kernel return codes: everything computed
DONE = 0
#: some (member, axis) plan violates a constraint: the QP must finish the plan, then :func:`invert_tick`
PLAN_VIOLATED = 1
#: a 3x3 solve is left to numpy (non-finite entries, zero or subnormal pivot)
SOLVE_NUMPY = 2

# OpenBLAS (Haswell kernels) keeps a dgemm on one thread and one K block up to these sizes
# (interface/gemm.c: SMP_THRESHOLD_MIN * GEMM_MULTITHREAD_THRESHOLD; param.h: DGEMM_DEFAULT_Q).
_GEMM_ONE_THREAD_MNK = 65536 * 4
_GEMM_Q = 256
_DBL_MIN = 2.2250738585072014e-308

# Layout of the configuration rows (built once per controller).
CFG_AIR_DT, CFG_AIR_KP, CFG_AIR_KI, CFG_THR_LO, CFG_THR_HI, CFG_DELAY = range(6)
CFG_K_RATE = 6  # RateDI: 3 gains follow
CFG_TS, CFG_USE_PREV, CFG_INTEGRAL_ON, CFG_DT, CFG_V_MAX, CFG_W_MAX, CFG_KI_RATE = 6, 7, 8, 9, 10, 13, 16
N_CFG_DI = 9
N_CFG_MPC = 19


def mpc_supported(n_members: int, horizon: int) -> bool:
    """Whether :func:`rate_mpc_tick` reproduces numpy's product for this size (see the module docstring)."""
    return horizon <= _GEMM_Q and (n_members == 1 or n_members * horizon * horizon <= _GEMM_ONE_THREAD_MNK)


# --- fused multiply-add (BLAS kernels use it; the twin's formulas never do) ---------------------

if ENABLED:
    from llvmlite import ir
    from numba.core import types
    from numba.extending import intrinsic

    @intrinsic
    def _fma_intrinsic(typingctx, a, b, c):
        sig = types.float64(types.float64, types.float64, types.float64)

        def codegen(context, builder, signature, args):
            d = ir.DoubleType()
            fn = builder.module.declare_intrinsic("llvm.fma", [d], ir.FunctionType(d, [d, d, d]))
            return builder.call(fn, args)

        return sig, codegen

    @kernel
    def fma(a: float, b: float, c: float) -> float:
        """``a * b + c`` rounded once (LLVM's llvm.fma: the vfmadd instruction, or libm's fma)."""
        return _fma_intrinsic(a, b, c)

else:

    def fma(a: float, b: float, c: float) -> float:
        """``a * b + c`` rounded once (exact rational arithmetic; without numba)."""
        if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c)):
            return a * b + c
        return float(Fraction(a) * Fraction(b) + Fraction(c))


# --- the 3x3 solve: OpenBLAS dgesv = getf2 (LU) + getrs (two trsv) ------------------------------


@kernel
def solve3(g: np.ndarray, rhs: np.ndarray, out: np.ndarray) -> bool:
    """``out = g^-1 rhs`` for a (3, 3) ``g``, as OpenBLAS's dgesv rounds it; False: left to numpy."""
    for i in range(3):
        if not math.isfinite(rhs[i]):
            return False
        for j in range(3):
            if not math.isfinite(g[i, j]):
                return False
    # column 0: pivot (first of the largest magnitudes), swap, scale by the reciprocal
    c00, c10, c20 = g[0, 0], g[1, 0], g[2, 0]
    p0 = 0
    big = abs(c00)
    if abs(c10) > big:
        p0, big = 1, abs(c10)
    if abs(c20) > big:
        p0 = 2
    u00 = c00 if p0 == 0 else c10 if p0 == 1 else c20
    if not abs(u00) >= _DBL_MIN:  # zero (singular: numpy raises) or subnormal (getf2 skips the scaling)
        return False
    a1 = c10 if p0 != 1 else c00  # rows 1 and 2 of column 0 after the swap
    a2 = c20 if p0 != 2 else c00
    rcp = 1.0 / u00
    l1 = a1 * rcp
    l2 = a2 * rcp
    # column 1: the row swap of pivot 0, then the update by column 0 (dgemv with one column)
    b0, b1, b2 = g[0, 1], g[1, 1], g[2, 1]
    u01 = b0 if p0 == 0 else b1 if p0 == 1 else b2
    m1 = b1 if p0 != 1 else b0
    m2 = b2 if p0 != 2 else b0
    m1 = m1 - l1 * u01
    m2 = m2 - l2 * u01
    p1 = 2 if abs(m2) > abs(m1) else 1
    if p1 == 2:
        m1, m2 = m2, m1
        l1, l2 = l2, l1
    u11 = m1
    if not abs(u11) >= _DBL_MIN:
        return False
    l21 = m2 * (1.0 / u11)
    # column 2: both swaps, the dot product for row 1, dgemv (two columns) for row 2
    e0, e1, e2 = g[0, 2], g[1, 2], g[2, 2]
    u02 = e0 if p0 == 0 else e1 if p0 == 1 else e2
    n1 = e1 if p0 != 1 else e0
    n2 = e2 if p0 != 2 else e0
    if p1 == 2:
        n1, n2 = n2, n1
    u12 = n1 - l1 * u02
    u22 = n2 - (l2 * u02 + l21 * u12)
    if not abs(u22) >= _DBL_MIN:
        return False
    # getrs: the same swaps on the right-hand side, then L y = b (unit diagonal), U x = y
    r0, r1, r2 = rhs[0], rhs[1], rhs[2]
    y0 = r0 if p0 == 0 else r1 if p0 == 1 else r2
    y1 = r1 if p0 != 1 else r0
    y2 = r2 if p0 != 2 else r0
    if p1 == 2:
        y1, y2 = y2, y1
    y1 = y1 - y0 * l1
    y2 = y2 - y0 * l2
    y2 = y2 - y1 * l21
    x2 = y2 / u22
    y0 = y0 - x2 * u02
    y1 = y1 - x2 * u12
    x1 = y1 / u11
    y0 = y0 - x1 * u01
    out[0] = y0 / u00
    out[1] = x1
    out[2] = x2
    return True


@kernel
def solve_rows(g: np.ndarray, rhs: np.ndarray, out: np.ndarray) -> bool:
    """:func:`solve3` of every row: ``g`` (N, 3, 3), ``rhs`` (N, 3) -> ``out`` (N, 3); False: one is left."""
    ok = True
    for i in range(g.shape[0]):
        ok &= solve3(g[i], rhs[i], out[i])
    return ok


# --- the MPC's batched product: numpy matmul -> OpenBLAS dgemm / dgemv --------------------------


@kernel
def _gemv_row(gain: np.ndarray, err: np.ndarray, out: np.ndarray) -> None:
    """``out = gain @ err`` for one (n, n) gain, as OpenBLAS's dgemv_t (Haswell) rounds it."""
    n = gain.shape[0]
    m3 = n & 3
    nb = n - m3  # the blocked part of each dot product; the last m3 terms are added after it
    n4 = n >> 2
    for r in range(n):
        out[r] = 0.0
    if nb > 0:
        for r in range(4 * n4):  # rows in fours: four FMA lanes, lane sums (0 + 2) + (1 + 3)
            s0 = 0.0
            s1 = 0.0
            s2 = 0.0
            s3 = 0.0
            for k in range(0, nb, 4):
                s0 = fma(gain[r, k], err[k], s0)
                s1 = fma(gain[r, k + 1], err[k + 1], s1)
                s2 = fma(gain[r, k + 2], err[k + 2], s2)
                s3 = fma(gain[r, k + 3], err[k + 3], s3)
            out[r] = out[r] + ((s0 + s2) + (s1 + s3))
        r = 4 * n4
        if n & 2:  # two rows: two lanes of multiply-then-add
            for rr in range(r, r + 2):
                s0 = 0.0
                s1 = 0.0
                for k in range(0, nb, 2):
                    s0 = s0 + gain[rr, k] * err[k]
                    s1 = s1 + gain[rr, k + 1] * err[k + 1]
                out[rr] = out[rr] + (s0 + s1)
            r += 2
        if n & 1:  # one row: two two-lane accumulators
            s0 = 0.0
            s1 = 0.0
            t0 = 0.0
            t1 = 0.0
            k = 0
            if nb & 2:
                s0 = s0 + gain[r, 0] * err[0]
                s1 = s1 + gain[r, 1] * err[1]
                k = 2
            while k < nb:
                s0 = s0 + gain[r, k] * err[k]
                s1 = s1 + gain[r, k + 1] * err[k + 1]
                t0 = t0 + gain[r, k + 2] * err[k + 2]
                t1 = t1 + gain[r, k + 3] * err[k + 3]
                k += 4
            out[r] = out[r] + ((t0 + s0) + (t1 + s1))
    for r in range(n):  # the last n % 4 terms (C code, contracted to FMAs by the compiler)
        if m3 == 1:
            out[r] = fma(gain[r, nb], err[nb], out[r])
        elif m3 == 2:
            out[r] = out[r] + fma(gain[r, nb], err[nb], gain[r, nb + 1] * err[nb + 1])
        elif m3 == 3:
            t = fma(gain[r, nb], err[nb], gain[r, nb + 1] * err[nb + 1])
            out[r] = out[r] + fma(gain[r, nb + 2], err[nb + 2], t)


@kernel
def _gemm_row(gain: np.ndarray, err: np.ndarray, four_block: bool, out: np.ndarray) -> None:
    """``out = gain @ err`` for one member of several, as OpenBLAS's dgemm (Haswell) rounds it.

    ``four_block``: the member is in one of OpenBLAS's blocks of four members (all but
    the last ``N % 4``).
    """
    n = gain.shape[0]
    for r in range(n):
        if four_block and (n & 1) and r == n - 1:  # KERNEL4x1: K by eights into four accumulators
            s0 = 0.0
            s1 = 0.0
            s2 = 0.0
            s3 = 0.0
            k8 = n - (n & 7)
            for k in range(0, k8, 4):
                s0 = fma(gain[r, k], err[k], s0)
                s1 = fma(gain[r, k + 1], err[k + 1], s1)
                s2 = fma(gain[r, k + 2], err[k + 2], s2)
                s3 = fma(gain[r, k + 3], err[k + 3], s3)
            for k in range(k8, n):
                s0 = fma(gain[r, k], err[k], s0)
            s = (s0 + s1) + (s2 + s3)
        else:
            s = 0.0
            for k in range(n):
                s = fma(gain[r, k], err[k], s)
        out[r] = 0.0 + s  # C = alpha * acc + C with C zeroed (beta = 0)


@kernel
def _closed_form_member(gain: np.ndarray, err: np.ndarray, n_members: int, i: int, out: np.ndarray) -> None:
    """Member ``i``'s unconstrained plan (3, n) of errors ``err`` (3, n): numpy's matmul of N members."""
    four_block = i < n_members - n_members % 4
    for a in range(3):
        if n_members == 1:
            _gemv_row(gain[a], err[a], out[a])
        else:
            _gemm_row(gain[a], err[a], four_block, out[a])


@kernel
def closed_form_rows(gain: np.ndarray, err: np.ndarray, out: np.ndarray) -> None:
    """``np.matmul(gain, err.transpose(1, 2, 0)).transpose(2, 0, 1)``: gain (3, n, n), err (N, 3, n)."""
    for i in range(err.shape[0]):
        _closed_form_member(gain, err[i], err.shape[0], i, out[i])


# --- the pieces of a tick -------------------------------------------------------------------------


@kernel
def _front(
    x: np.ndarray,
    vt_ref: np.ndarray,
    u_prev: np.ndarray,
    trim: np.ndarray,
    integral: np.ndarray,
    consts: np.ndarray,
    env: np.ndarray,
    layers: np.ndarray,
    cfg: np.ndarray,
    thr: np.ndarray,
    integral_new: np.ndarray,
    xp: np.ndarray,
) -> None:
    """Airspeed PI (AirspeedPI.step_floats) and latency prediction (OnboardModel.predict_floats)."""
    dt, kp, ki = cfg[CFG_AIR_DT], cfg[CFG_AIR_KP], cfg[CFG_AIR_KI]
    lo, hi = cfg[CFG_THR_LO], cfg[CFG_THR_HI]
    delay = cfg[CFG_DELAY]
    xdot = np.empty(12)
    for i in range(x.shape[0]):
        err = vt_ref[i] - x[i, 3]
        i0 = integral[i]
        acc = i0 + err * dt
        raw = trim[i] + kp * err + ki * acc
        thr[i] = lo if raw < lo else hi if raw > hi else raw  # np.clip (NaN stays NaN)
        wind_up = (raw > hi and err > 0.0) or (raw < lo and err < 0.0)
        integral_new[i] = i0 if wind_up else acc
        if delay <= 0.0:
            for j in range(12):
                xp[i, j] = x[i, j]
        else:
            derivatives_row(consts[i], x[i], u_prev[i], env, layers, xdot)
            for j in range(12):
                xp[i, j] = x[i, j] + delay * xdot[j]


@kernel
def _invert(
    xp: np.ndarray,
    v: np.ndarray,
    thr: np.ndarray,
    consts: np.ndarray,
    env: np.ndarray,
    layers: np.ndarray,
    sat: np.ndarray,
    u: np.ndarray,
) -> bool:
    """OnboardModel.invert_floats into ``u[:, :3]`` (clipped) and ``sat``; ``u[:, 3] = thr``.

    False: a solve is left to numpy (then ``u`` and ``sat`` are incomplete).
    """
    w4 = np.empty((4, 3))
    g = np.empty((3, 3))
    rhs = np.empty(3)
    delta = np.empty(3)
    for i in range(xp.shape[0]):
        k = consts[i]
        rho = density(env[0] - xp[i, 2], layers)
        basis_row(k, xp[i], thr[i], rho, w4)
        for r in range(3):
            f = w4[0, r]
            for j in range(3):
                g[r, j] = w4[1 + j, r] - f
            rhs[r] = v[i, r] - f
        if not solve3(g, rhs, delta):
            return False
        for j in range(3):
            d = delta[j]
            lo, hi = k[U_LO0 + j], k[U_HI0 + j]
            c = hi if d > hi else lo if d < lo else d  # np.clip, NaN kept
            u[i, j] = c
            sat[i, j] = c != d
        u[i, 3] = thr[i]
    return True


@kernel
def invert_tick(
    xp: np.ndarray,
    v: np.ndarray,
    thr: np.ndarray,
    consts: np.ndarray,
    env: np.ndarray,
    layers: np.ndarray,
    sat: np.ndarray,
    u: np.ndarray,
) -> int:
    """The inversion alone (after a QP finished the plan): :data:`DONE` or :data:`SOLVE_NUMPY`."""
    return DONE if _invert(xp, v, thr, consts, env, layers, sat, u) else SOLVE_NUMPY


@kernel
def rate_di_tick(
    x: np.ndarray,
    omega_ref: np.ndarray,
    vt_ref: np.ndarray,
    u_prev: np.ndarray,
    trim: np.ndarray,
    integral: np.ndarray,
    consts: np.ndarray,
    env: np.ndarray,
    layers: np.ndarray,
    cfg: np.ndarray,
    thr: np.ndarray,
    integral_new: np.ndarray,
    xp: np.ndarray,
    v: np.ndarray,
    sat: np.ndarray,
    u: np.ndarray,
) -> int:
    """One RateDI tick: throttle, prediction, ``v = K_omega (omega_ref - omega_pred)``, inversion.

    Returns :data:`DONE` or :data:`SOLVE_NUMPY` (``thr``, ``integral_new``, ``xp``, ``v`` are set).
    """
    _front(x, vt_ref, u_prev, trim, integral, consts, env, layers, cfg, thr, integral_new, xp)
    for i in range(x.shape[0]):
        for a in range(3):
            v[i, a] = cfg[CFG_K_RATE + a] * (omega_ref[i, a] - xp[i, 9 + a])
    return DONE if _invert(xp, v, thr, consts, env, layers, sat, u) else SOLVE_NUMPY


@kernel
def rate_mpc_tick(
    x: np.ndarray,
    rates: np.ndarray,
    idx: np.ndarray,
    vt_ref: np.ndarray,
    u_prev: np.ndarray,
    v_prev: np.ndarray,
    rate_integral: np.ndarray,
    trim: np.ndarray,
    integral: np.ndarray,
    consts: np.ndarray,
    env: np.ndarray,
    layers: np.ndarray,
    cfg: np.ndarray,
    gain: np.ndarray,
    gain_prev: np.ndarray,
    thr: np.ndarray,
    integral_new: np.ndarray,
    xp: np.ndarray,
    plan_v: np.ndarray,
    plan_rates: np.ndarray,
    z_plan: np.ndarray,
    violated: np.ndarray,
    v0: np.ndarray,
    v_cmd: np.ndarray,
    sat: np.ndarray,
    u: np.ndarray,
    rate_integral_new: np.ndarray,
) -> int:
    """One RateMPC tick in the closed form (RateMPC.step, IntegratorMPC.solve without a QP).

    ``rates`` (N, H + 1, 3) is the rate reference, ``idx`` (n,) its columns r_{k+1+s} ..
    r_{k+n+s}; the plans ``plan_v``, ``plan_rates`` (N, 3, n) and ``violated`` (N, 3) are
    always set, the warm start ``z_plan = ts * plan_v`` and the first moves ``v0`` (N, 3)
    when no plan violates a constraint. Returns
    :data:`PLAN_VIOLATED` (stopped after the plans), :data:`SOLVE_NUMPY` (``v_cmd`` set,
    the inversion and what follows it left to the caller) or :data:`DONE`.
    """
    _front(x, vt_ref, u_prev, trim, integral, consts, env, layers, cfg, thr, integral_new, xp)
    nm, n = x.shape[0], gain.shape[1]
    ts = cfg[CFG_TS]
    use_prev = cfg[CFG_USE_PREV] != 0.0
    err = np.empty((3, n))
    any_violated = False
    for i in range(nm):
        # IntegratorMPC.unconstrained: err = ref - omega0, V = K err (+ k_p v_prev)
        for a in range(3):
            w0 = xp[i, 9 + a]
            for c in range(n):
                err[a, c] = rates[i, idx[c], a] - w0
        _closed_form_member(gain, err, nm, i, plan_v[i])
        for a in range(3):
            if use_prev:
                for c in range(n):
                    plan_v[i, a, c] = plan_v[i, a, c] + gain_prev[a, c] * v_prev[i, a]
            # rates = omega0 + ts * cumsum(v); violated: any |v| > v_max or |rate| > omega_max
            w0 = xp[i, 9 + a]
            vmax, wmax = cfg[CFG_V_MAX + a], cfg[CFG_W_MAX + a]
            bad = False
            s = plan_v[i, a, 0]
            for c in range(n):
                if c > 0:
                    s = s + plan_v[i, a, c]
                vc = plan_v[i, a, c]
                rc = w0 + ts * s
                plan_rates[i, a, c] = rc
                bad |= abs(vc) > vmax
                bad |= abs(rc) > wmax
            violated[i, a] = bad
            any_violated |= bad
    if any_violated:
        return PLAN_VIOLATED
    integral_on = cfg[CFG_INTEGRAL_ON] != 0.0
    for i in range(nm):
        for a in range(3):
            for c in range(n):
                z_plan[i, a, c] = ts * plan_v[i, a, c]  # IntegratorMPC's next warm start
            first = plan_v[i, a, 0]
            v0[i, a] = first
            v_cmd[i, a] = first + cfg[CFG_KI_RATE + a] * rate_integral[i, a] if integral_on else first
    if not _invert(xp, v_cmd, thr, consts, env, layers, sat, u):
        return SOLVE_NUMPY
    dt = cfg[CFG_DT]
    for i in range(nm):
        for a in range(3):
            if integral_on:
                # the measured error r_k - omega_k, held where the surface saturated (anti-windup)
                step = 0.0 if sat[i, a] else dt * (rates[i, 0, a] - x[i, 9 + a])
                rate_integral_new[i, a] = rate_integral[i, a] + step
            else:
                rate_integral_new[i, a] = rate_integral[i, a]
    return DONE
