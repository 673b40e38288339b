"""The cost of the shared turbulence field against the independent series, per member and step.

What is measured, for N members spread over 2 km, flying level at 25 m/s through moderate
turbulence at 1050 m (one sample per step of 0.005 s, as a run takes it):

``twin-independent``
    ``WindField.sample`` with one Dryden series per member (the twin's generator before the
    shared field; JSBSim's own generator is not in Python and is not measured here);
``twin-shared``
    ``WindField.sample`` in the shared frozen field: the mean wind, the field at each member and
    its span difference (p), the q, r filters;
``jsbsim-feed``
    ``TurbulenceField.gusts_ned``: what the JSBSim backend computes before each step to write
    ``atmosphere/gust-*-fps`` (the field at each member, no rates);
``jsbsim-independent`` / ``jsbsim-shared``
    ``JSBSimBackend.step`` (trimmed, constant command) with JSBSim's own Dryden generator per
    FDM (``atmosphere/turb-type`` 3), or with the shared field written through its gust
    properties: what the setting costs a JSBSim run (``--steps`` / 5 steps).

All paths and both N are interleaved within each repetition (a slow spell of the shared machine
hits them alike); the table gives the median over the repetitions of the CPU time per member and
step (microseconds) and the paired ratios shared / independent (the same repetition's times).
The scaling column divides the per-member cost at N = 64 by that at N = 2 (1.0: linear in N).
Memory: the field keeps M = 64 modes (7 numbers each) whatever the number of members or the
area; per member, 4 numbers of filter state.

Usage::

    python -m benchmarks.bench_turbulence_field            # N = 2 and 64, ~30 s on 2 cores
    python -m benchmarks.bench_turbulence_field --reps 3 --steps 400
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from uav_jsbsim.model.environment import TurbulenceSection, WindField, WindSection, air_config

DT_S = 0.005
NS = (2, 64)
PATHS = ("twin-independent", "twin-shared", "jsbsim-feed", "jsbsim-independent", "jsbsim-shared")
#: each path's baseline for the paired ratio
BASELINE = {"jsbsim-independent": "jsbsim-independent", "jsbsim-shared": "jsbsim-independent"}


def _field(kind: str, n: int) -> tuple[WindField, np.ndarray]:
    field = WindField(air_config(_wind(kind), 0, n), wingspan_m=2.9, h_ref_m=1000.0, dt_s=DT_S)
    x = np.zeros((n, 12))
    x[:, 0] = np.linspace(0.0, 2000.0, n)  # spread over 2 km
    x[:, 1] = np.linspace(0.0, 300.0, n)
    x[:, 2], x[:, 3], x[:, 8] = -50.0, 25.0, 0.78
    field.warm_up()
    field.reset(x)
    return field, x


def _wind(kind: str) -> WindSection:
    return WindSection(
        speed_m_s=8.0,
        from_deg=315.0,
        turbulence=TurbulenceSection(model="milspec", severity="moderate", field=kind),
    )


def _time_jsbsim(kind: str, n: int, steps: int, trimmed) -> float:
    from uav_jsbsim.backends.jsbsim_backend import EarthOptions, JSBSimBackend

    backend = JSBSimBackend(n, DT_S, earth=EarthOptions(h_ref_m=1000.0), air=air_config(_wind(kind), 0, n))
    x0 = np.tile(trimmed.state(psi_rad=0.78), (n, 1))
    x0[:, 0] = np.linspace(0.0, 2000.0, n)
    u0 = np.tile(trimmed.command(), (n, 1))
    backend.warm_up()
    backend.reset(x0, u0)
    t0 = time.process_time()
    for _ in range(steps):
        backend.step(u0)
    return (time.process_time() - t0) / (steps * n)


def _time_path(path: str, n: int, steps: int, trimmed=None) -> float:
    """CPU seconds per member and step of ``path`` over ``steps`` samples."""
    if path.startswith("jsbsim-") and path != "jsbsim-feed":
        return _time_jsbsim(path.removeprefix("jsbsim-"), n, max(steps // 5, 1), trimmed)
    field, x = _field("independent" if path == "twin-independent" else "shared", n)
    out = np.empty((n, 3))
    t0 = time.process_time()
    if path == "jsbsim-feed":
        for k in range(steps):
            field.shared.gusts_ned(5.0 + k * DT_S, x, out)
    else:
        for k in range(steps):
            x[:, 0] += 25.0 * DT_S
            field.sample(k + 1, (k + 1) * DT_S, x)
    return (time.process_time() - t0) / (steps * n)


def measure(reps: int, steps: int) -> dict[tuple[str, int], list[float]]:
    from uav_jsbsim.analysis.trim import trim
    from uav_jsbsim.backends.jsbsim_backend import EarthOptions, JSBSimBackend, quiet_jsbsim

    quiet_jsbsim()
    trimmed = trim(JSBSimBackend(1, DT_S, earth=EarthOptions(h_ref_m=1000.0)), 25.0, altitude_m=1000.0)
    times: dict[tuple[str, int], list[float]] = {(p, n): [] for p in PATHS for n in NS}
    for _ in range(reps):
        for n in NS:
            for p in PATHS:
                times[(p, n)].append(_time_path(p, n, steps, trimmed))
    return times


def table(times: dict[tuple[str, int], list[float]]) -> str:
    lines = [
        "| path | N | us per member-step | / independent (paired) | per member, N=64 / N=2 |",
        "|---|---:|---:|---:|---:|",
    ]
    for p in PATHS:
        for n in NS:
            us = statistics.median(times[(p, n)]) * 1e6
            ratio = statistics.median(
                a / b
                for a, b in zip(times[(p, n)], times[(BASELINE.get(p, "twin-independent"), n)], strict=True)
            )
            scale = statistics.median(
                a / b for a, b in zip(times[(p, NS[-1])], times[(p, NS[0])], strict=True)
            )
            lines.append(f"| {p} | {n} | {us:.2f} | {ratio:.2f} | {scale:.2f} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=5, help="repetitions (default 5)")
    ap.add_argument("--steps", type=int, default=1000, help="samples per path and repetition (default 1000)")
    args = ap.parse_args(argv)
    if args.reps < 1 or args.steps < 1:
        ap.error("--reps and --steps must be >= 1")
    print(table(measure(args.reps, args.steps)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
