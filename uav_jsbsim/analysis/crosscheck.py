"""Cross-validation of the twin against JSBSim under the same open-loop inputs.

Both backends start from the same trimmed state (JSBSim's trim) and receive the
same command at every step; their trajectories and differences go to one tidy
CSV (``source`` = ``jsbsim`` | ``twin`` | ``difference``, difference = JSBSim
minus twin, heading wrapped to (-pi, pi]).
"""

from __future__ import annotations

import io
import json
import math
import time
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np
import pandas as pd

from uav_jsbsim.analysis.trim import Trim, trim
from uav_jsbsim.angles import wrap_pi
from uav_jsbsim.backends.jsbsim_backend import EarthOptions, JSBSimBackend
from uav_jsbsim.backends.twin_backend import TwinBackend
from uav_jsbsim.errors import UserError
from uav_jsbsim.model.atmosphere import check_altitude
from uav_jsbsim.model.environment import RecordedAir, WindSection, air_config
from uav_jsbsim.model.params import AircraftParams
from uav_jsbsim.model.twin import Environment
from uav_jsbsim.state import COMMAND_NAMES, PSI, STATE_NAMES

INPUT_COLUMNS = ("t_s", "aileron_rad", "elevator_rad", "rudder_rad", "throttle")
#: Step sizes (s) a cross-check accepts: the mission files' coarsest step (0.05 s) down to
#: 0.1 ms (finer steps only multiply the step count).
DT_RANGE_S = (1e-4, 0.05)
#: Most steps a cross-check flies. It keeps both trajectories and their difference in memory
#: and writes them to one CSV: measured at 1e5 steps (500 s at 5 ms), 2.0 kB of memory and
#: 0.7 kB of CSV per step and 14 s of wall time. So this bound is about 1.2 GB, 350 MB of
#: CSV and a minute or so; 2500 s at the default 5 ms.
MAX_STEPS = 500_000
#: Largest inputs file read (bytes); 1e6 rows of five numbers fit in about 60 MB.
MAX_INPUTS_BYTES = 100_000_000


def crosscheck_steps(duration_s: float, dt_s: float) -> int:
    """Number of steps of a cross-check, or a UserError naming --duration / --dt and the bound."""
    lo, hi = DT_RANGE_S
    if not lo <= dt_s <= hi:
        raise UserError(f"--dt must be within [{lo:g}, {hi:g}] s, got {dt_s!r}")
    if not math.isfinite(duration_s) or duration_s <= 0:
        raise UserError(f"--duration must be a positive number of seconds, got {duration_s!r}")
    ratio = duration_s / dt_s
    n = round(ratio)
    if n < 1:
        raise UserError(f"--duration {duration_s:g} s is shorter than one --dt step ({dt_s:g} s)")
    if n > MAX_STEPS:
        raise UserError(
            f"--duration {duration_s:g} s at --dt {dt_s:g} s is {n:.3g} steps, more than the "
            f"{MAX_STEPS:,} a cross-check holds; shorten --duration or lengthen --dt"
        )
    if abs(ratio - n) > 1e-6 * max(1.0, ratio):
        raise UserError(
            f"--duration {duration_s:g} s is not a whole number of --dt {dt_s:g} s steps ({ratio:.6g}); "
            f"use --duration {n * dt_s:g}"
        )
    return n


#: columns of the applied wind (NED, m/s), written when the cross-check flies in moving air
WIND_COLUMNS = ("wind_n_m_s", "wind_e_m_s", "wind_d_m_s")


@dataclass(frozen=True)
class Tolerances:
    """Largest acceptable |JSBSim - twin| over the run (defaults: issue 2's targets)."""

    position_m: float = 0.5
    airspeed_m_s: float = 0.05
    angle_rad: float = 2e-3
    rate_rad_s: float = 1e-2

    def for_column(self, col: str) -> float:
        if col in ("x_m", "y_m", "z_m"):
            return self.position_m
        if col == "vt_m_s":
            return self.airspeed_m_s
        if col.endswith("_rad_s"):
            return self.rate_rad_s
        return self.angle_rad


@dataclass
class CrosscheckResult:
    frame: pd.DataFrame
    max_error: dict[str, float]
    rms_error: dict[str, float]
    tolerances: dict[str, float]
    passed: bool
    trim: Trim
    info: dict = field(default_factory=dict)


def builtin_inputs(tr: Trim, duration_s: float) -> pd.DataFrame:
    """Doublets on every control, then multi-sines on all four (absolute commands).

    Elevator doublet at 1 s, aileron at 4 s, rudder at 7 s (0.5 s halves),
    throttle at 10 s (1 s halves), multi-sines from 13 s on. Sampled every
    10 ms; the sequence is truncated at ``duration_s``.
    """
    t = np.round(np.arange(0.0, duration_s, 0.01), 10)
    u = np.tile(tr.command(), (len(t), 1))

    def doublet(t0: float, half: float, amp: float) -> np.ndarray:
        return np.where((t >= t0) & (t < t0 + half), amp, 0.0) - np.where(
            (t >= t0 + half) & (t < t0 + 2 * half), amp, 0.0
        )

    u[:, 1] += doublet(1.0, 0.5, 0.05)
    u[:, 0] += doublet(4.0, 0.5, 0.08)
    u[:, 2] += doublet(7.0, 0.5, 0.08)
    u[:, 3] += doublet(10.0, 1.0, 0.15)
    ms = t >= 13.0
    tm = t[ms]
    u[ms, 0] += 0.03 * np.sin(2 * np.pi * 0.7 * tm) + 0.02 * np.sin(2 * np.pi * 1.9 * tm)
    u[ms, 1] += 0.03 * np.sin(2 * np.pi * 0.5 * tm + 1.0) + 0.02 * np.sin(2 * np.pi * 1.3 * tm)
    u[ms, 2] += 0.03 * np.sin(2 * np.pi * 0.9 * tm + 2.0)
    u[ms, 3] += 0.1 * np.sin(2 * np.pi * 0.3 * tm)
    u[:, 3] = np.clip(u[:, 3], 0.0, 1.0)
    return pd.DataFrame({"t_s": t, **{c: u[:, i] for i, c in enumerate(INPUT_COLUMNS[1:])}})


def read_inputs(path: str | Path, params: AircraftParams, *, duration_s: float | None = None) -> pd.DataFrame:
    """Read and validate a control-history CSV (t_s, aileron_rad, elevator_rad, rudder_rad, throttle).

    Exactly those columns (any order); every cell a finite number; ``t_s`` >= 0
    and strictly increasing; every command within the aircraft's limits; with
    ``duration_s``, the first row before the end of the run (else no row would
    act). Each problem is one :class:`UserError` naming the file, the row and
    the column.
    """
    path = Path(path)

    def err(what: str) -> UserError:
        return UserError(f"inputs file {path}{what}")

    if not path.is_file():
        raise err(" does not exist (or is not a file)")
    size = path.stat().st_size
    if size > MAX_INPUTS_BYTES:
        raise err(f" is {size / 1e6:.0f} MB; the limit is {MAX_INPUTS_BYTES / 1e6:.0f} MB")
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise err(
            f" is not UTF-8 text (byte {exc.object[exc.start]:#04x} at offset "
            f"{exc.start}); save it as UTF-8 CSV"
        ) from None
    except OSError as exc:
        raise err(f" cannot be read ({exc.strerror or exc})") from None
    if not text.strip():
        raise err(f" is empty; it needs the header {','.join(INPUT_COLUMNS)} and rows")
    try:
        df = pd.read_csv(io.StringIO(text), dtype=str, keep_default_na=False, skipinitialspace=True)
    except Exception as exc:  # pandas raises several types for malformed text
        reason = " ".join(str(exc).split())
        raise err(f" is not a readable CSV ({reason})") from None
    cols = [str(c).strip() for c in df.columns]
    df.columns = cols
    missing = [c for c in INPUT_COLUMNS if c not in cols]
    extra = [c for c in cols if c not in INPUT_COLUMNS]
    if missing or extra:
        what = f"lacks column(s) {missing}" if missing else f"has unknown column(s) {extra}"
        raise err(
            f" {what}; it needs exactly the header "
            f"{','.join(INPUT_COLUMNS)} (absolute commands, rad and 0..1)"
        )
    if df.empty:
        raise err(" has a header but no rows")
    for c in INPUT_COLUMNS:
        vals = pd.to_numeric(df[c].str.strip(), errors="coerce").to_numpy(dtype=float, na_value=np.nan)
        bad = ~np.isfinite(vals)
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            raise err(
                f": column {c} has a missing, NaN, infinite or non-numeric value "
                f"at data row {row + 1} ({df[c].iloc[row]!r}); every cell must be a finite number"
            )
        df[c] = vals
    t = df["t_s"].to_numpy()
    if t[0] < 0:
        raise err(f": t_s starts at {t[0]:g} s; times count from 0 s, the start of the run")
    dt = np.diff(t)
    if np.any(dt <= 0):
        row = int(np.flatnonzero(dt <= 0)[0]) + 1
        raise err(
            f": t_s must be strictly increasing, but data row {row + 1} "
            f"(t_s={t[row]:g}) does not come after data row {row} (t_s={t[row - 1]:g})"
        )
    if duration_s is not None and t[0] >= duration_s:
        raise err(
            f": its first row is at t_s={t[0]:g} s, after the run ends "
            f"(--duration {duration_s:g} s), so no row would act"
        )
    for name, col in zip(("aileron", "elevator", "rudder", "throttle"), INPUT_COLUMNS[1:], strict=True):
        lo, hi = params.limits[name]
        v = df[col].to_numpy()
        out = (v < lo - 1e-12) | (v > hi + 1e-12)
        if out.any():
            row = int(np.flatnonzero(out)[0])
            raise err(
                f": {col}={v[row]:g} at data row {row + 1} is outside the "
                f"aircraft's limits [{lo:g}, {hi:g}]; scale the input into that range"
            )
    return df[list(INPUT_COLUMNS)].reset_index(drop=True)


def command_schedule(inputs: pd.DataFrame, u_trim: np.ndarray, dt_s: float, n_steps: int) -> np.ndarray:
    """Commands at each step time k*dt (zero-order hold; trim before the first row)."""
    t = np.arange(n_steps) * dt_s
    t_in = inputs["t_s"].to_numpy()
    idx = np.searchsorted(t_in, t + 1e-9, side="right") - 1
    u = np.tile(u_trim, (n_steps, 1))
    have = idx >= 0
    u[have] = inputs[list(INPUT_COLUMNS[1:])].to_numpy()[idx[have]]
    return u


@dataclass(frozen=True)
class CrosscheckSettings:
    """The flight :func:`run_crosscheck` flies on both backends.

    Attributes
    ----------
    aircraft : JSBSim aircraft name
    airspeed_m_s : trim airspeed (m/s)
    altitude_m : trim altitude (m MSL)
    temperature_offset_K : ISA temperature offset (K)
    duration_s : flight time (s)
    dt_s : step (s)
    earth : ``"flat"`` or ``"wgs84"`` (JSBSim's earth; the twin's is flat)
    wind : a mission's ``[wind]`` table, None (or still air): no wind
    seed : the wind's random seed
    ground_altitude_m : ground altitude (m MSL) of the wind's boundary layer
    """

    aircraft: str = "aerosonde"
    airspeed_m_s: float = 25.0
    altitude_m: float = 1000.0
    temperature_offset_K: float = 0.0
    duration_s: float = 20.0
    dt_s: float = 0.005
    earth: str = "flat"
    wind: WindSection | None = None
    seed: int = 0
    ground_altitude_m: float = 0.0


@dataclass
class _Flight:
    """One backend's flight: states (n + 1, 12), the air JSBSim applied (n + 1, 1, 3) each, wall time (s)."""

    x: np.ndarray
    wind_ned_m_s: np.ndarray
    turbulence_pqr_rad_s: np.ndarray
    wall_time_s: float


def _fly(backend: JSBSimBackend | TwinBackend, tr: Trim, u: np.ndarray, record_air: bool = False) -> _Flight:
    """Fly ``backend`` from the trim through the commands ``u`` (n, 4), recording the air it applied if asked
    (else the air is left zero)."""
    n = len(u)
    x = np.empty((n + 1, 12))
    wind_log, pqr_log = np.zeros((n + 1, 1, 3)), np.zeros((n + 1, 1, 3))
    x[0] = backend.reset(tr.state(), tr.command())[0]
    if record_air:
        wind_log[0], pqr_log[0] = backend.wind_ned_m_s, backend.turbulence_pqr_rad_s
    t0 = time.perf_counter()
    for k in range(n):
        x[k + 1] = backend.step(u[k : k + 1])[0]
        if record_air:
            wind_log[k + 1], pqr_log[k + 1] = backend.wind_ned_m_s, backend.turbulence_pqr_rad_s
    return _Flight(x, wind_log, pqr_log, time.perf_counter() - t0)


def _frame(s: CrosscheckSettings, jsb: _Flight, twin: _Flight, u: np.ndarray, with_air: bool) -> tuple:
    """The long table: both flights and their difference, with the commands (and the air) of each step;
    and the difference (n + 1, 12), heading wrapped."""
    diff = jsb.x - twin.x
    diff[:, PSI] = wrap_pi(diff[:, PSI])
    t = np.arange(len(u) + 1) * s.dt_s
    u_log = np.vstack([u, u[-1:]])  # command written at each step (last one repeated)
    frames = []
    for source, arr in (("jsbsim", jsb.x), ("twin", twin.x), ("difference", diff)):
        f = pd.DataFrame(arr, columns=list(STATE_NAMES))
        f.insert(0, "source", source)
        f.insert(0, "t_s", t)
        for i, c in enumerate(COMMAND_NAMES):
            f[c] = u_log[:, i]
        if with_air:  # the air both flew in (the twin replays JSBSim's)
            for i, c in enumerate(WIND_COLUMNS):
                f[c] = jsb.wind_ned_m_s[:, 0, i] if source != "difference" else 0.0
        frames.append(f)
    return pd.concat(frames, ignore_index=True), diff


#: the settings ``summary.json`` records (the air's only when it flies in moving air)
_INFO_SETTINGS = tuple(
    f.name for f in fields(CrosscheckSettings) if f.name not in ("wind", "seed", "ground_altitude_m")
)


def _info(s: CrosscheckSettings, jsb: _Flight, twin: _Flight, with_air: bool) -> dict:
    """The run's settings and wall times for ``summary.json``."""
    info = {k: getattr(s, k) for k in _INFO_SETTINGS} | {
        "steps": len(jsb.x) - 1,
        "wall_time_jsbsim_s": jsb.wall_time_s,
        "wall_time_twin_s": twin.wall_time_s,
    }
    if with_air:
        from uav_jsbsim.config import to_dict

        info["wind"] = to_dict(s.wind)
        info["seed"] = s.seed
        info["max_wind_m_s"] = float(np.max(np.linalg.norm(jsb.wind_ned_m_s[:, 0], axis=1)))
        info["max_turbulence_rate_rad_s"] = float(np.max(np.abs(jsb.turbulence_pqr_rad_s)))
    return info


def run_crosscheck(
    settings: CrosscheckSettings | None = None,
    *,
    inputs: pd.DataFrame | None = None,
    tolerances: Tolerances | None = None,
) -> CrosscheckResult:
    """Fly both backends from JSBSim's trim with the same commands and compare.

    ``settings`` (default :class:`CrosscheckSettings` ()): the flight. With a
    ``wind`` (a mission's ``[wind]`` table, its ``seed`` and ground altitude,
    m MSL) JSBSim flies in it with its own wind, gust and turbulence models,
    and the twin replays the air JSBSim applied at every step
    (:class:`~uav_jsbsim.model.environment.RecordedAir`). The trim is flown in
    still air (a steady wind does not change the air-relative trim).
    ``inputs``: the command table (default :func:`builtin_inputs`).
    """
    s = CrosscheckSettings() if settings is None else settings
    n = crosscheck_steps(s.duration_s, s.dt_s)
    check_altitude(s.altitude_m, "--altitude")
    tol = tolerances or Tolerances()
    air = None if s.wind is None or s.wind.is_still else air_config(s.wind, s.seed, 1, s.ground_altitude_m)
    earth = EarthOptions(model=s.earth, h_ref_m=s.altitude_m, temperature_offset_K=s.temperature_offset_K)
    jsb = JSBSimBackend(1, s.dt_s, aircraft=s.aircraft, earth=earth, air=air)
    tr = trim(
        jsb,
        s.airspeed_m_s,
        altitude_m=s.altitude_m,
        temperature_offset_K=s.temperature_offset_K,
        name="jsbsim",
    )
    u = command_schedule(
        builtin_inputs(tr, s.duration_s) if inputs is None else inputs, tr.command(), s.dt_s, n
    )
    flown = _fly(jsb, tr, u, air is not None)
    replay = None if air is None else RecordedAir(flown.wind_ned_m_s, flown.turbulence_pqr_rad_s)
    env = Environment(h_ref_m=s.altitude_m, temperature_offset_K=s.temperature_offset_K)
    twin = _fly(TwinBackend(1, s.dt_s, params=jsb.params, env=env, air=replay), tr, u)
    frame, diff = _frame(s, flown, twin, u, air is not None)
    max_err = {c: float(np.max(np.abs(diff[:, i]))) for i, c in enumerate(STATE_NAMES)}
    rms_err = {c: float(np.sqrt(np.mean(diff[:, i] ** 2))) for i, c in enumerate(STATE_NAMES)}
    tols = {c: tol.for_column(c) for c in STATE_NAMES}
    passed = all(max_err[c] <= tols[c] for c in STATE_NAMES)
    return CrosscheckResult(frame, max_err, rms_err, tols, passed, tr, _info(s, flown, twin, air is not None))


def write_crosscheck(result: CrosscheckResult, out_dir: str | Path) -> dict:
    """Write crosscheck.csv, crosscheck.png and summary.json into ``out_dir``; return the summary."""
    from uav_jsbsim.analysis.crosscheck_plot import plot_crosscheck

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)  # normally claimed (checked, locked) by the caller already
    result.frame.to_csv(out / "crosscheck.csv", index=False, float_format="%.10g")
    plot_crosscheck(result.frame, out / "crosscheck.png", result.tolerances)
    failed = [c for c in result.max_error if result.max_error[c] > result.tolerances[c]]
    summary = {
        "passed": result.passed,
        "failed_columns": failed,
        "max_error": result.max_error,
        "rms_error": result.rms_error,
        "tolerance": result.tolerances,
        "trim": result.trim.as_dict(),
        "settings": result.info,
    }
    tmp = out / "summary.json.tmp"
    tmp.write_text(json.dumps(summary, indent=2))
    tmp.replace(out / "summary.json")
    return summary
