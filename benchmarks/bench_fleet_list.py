"""Wall time of a cold ``uav-jsbsim aircraft list`` of the whole fleet, and where it goes.

Cold: the list's and the trim ranges' caches are empty (a fresh temporary ``XDG_CACHE_HOME``);
numba's compiled kernels are kept where they are (``NUMBA_CACHE_DIR`` set to the user's cache
folder), since any run of the project compiles them once after an install. Printed: the wall time
of each stage (the rows read back from the cache, the refusals read from the files alone, the
children loading JSBSim and trimming), the CPU time the children spent in all and the aircraft
that spent the most, and the load average of the machine (the list shares its cores).

    python -m benchmarks.bench_fleet_list [--workers 2] [--altitude 1000] [--names c172p pa28 ...]
                                          [--verify]

``--verify`` then trims every table-driven aircraft the list calls flyable with FGTrim on a fresh
executive (not the list's search) at the low end, the middle and the high end of its listed range.
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--altitude", type=float, default=1000.0)
    ap.add_argument("--names", nargs="*", default=None, help="aircraft (default: all found)")
    ap.add_argument("--time-limit", type=float, default=None, help="CPU s per aircraft (the list's default)")
    ap.add_argument("--all", action="store_true", help="print every child's CPU time")
    ap.add_argument("--verify", action="store_true", help="FGTrim each flyable aircraft at its listed speeds")
    args = ap.parse_args(argv)
    home = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    os.environ.setdefault("NUMBA_CACHE_DIR", str(Path(home) / "uav_jsbsim"))  # the compiled kernels stay
    os.environ.setdefault("JSBSIM_DEBUG", "0")
    with tempfile.TemporaryDirectory(prefix="uav_jsbsim_cold_") as tmp:
        os.environ["XDG_CACHE_HOME"] = tmp  # the list's and the ranges' caches: empty
        from uav_jsbsim.analysis.fleet_survey import run_survey

        load0 = os.getloadavg()[0]
        from uav_jsbsim.analysis.fleet_survey import TIME_LIMIT_S

        limit = TIME_LIMIT_S if args.time_limit is None else args.time_limit
        res = run_survey(args.names, altitude_m=args.altitude, workers=args.workers, time_limit_s=limit)
        load1 = os.getloadavg()[0]
    flyable = [r for r in res.rows if r.flyable]
    by_reason: dict[str, int] = {}
    for r in res.rows:
        key = "flyable" if r.flyable else r.reason.split(":")[0].split("(")[0].strip()[:40]
        by_reason[key] = by_reason.get(key, 0) + 1
    print(
        f"cold list of {len(res.rows)} aircraft, {args.workers} workers, at {args.altitude:g} m, "
        f"time limit {limit:g} s of CPU"
    )
    print(f"  wall {res.stages['total']:.1f} s: " + ", ".join(
        f"{k} {v:.1f} s" for k, v in res.stages.items() if k != "total"
    ))  # fmt: skip
    print(f"  children: {len(res.cpu_s)} aircraft, {sum(res.cpu_s.values()):.1f} s of CPU in all")
    top = sorted(res.cpu_s.items(), key=lambda kv: -kv[1])[: None if args.all else 8]
    print("  most CPU: " + ", ".join(f"{n} {s:.1f} s" for n, s in top))
    done = {n: s for n, s in res.longest_call_s.items() if n in res.cpu_s and not _timed_out(res, n)}
    top = sorted(done.items(), key=lambda kv: -kv[1])[:8]
    print("  longest single FGTrim (aircraft that finished): " + ", ".join(f"{n} {s:.2f} s" for n, s in top))
    print(f"  load average (1 min) {load0:.1f} before, {load1:.1f} after; {os.cpu_count()} cores")
    print(f"  {len(flyable)} flyable: " + ", ".join(
        f"{r.name} {r.trim_range_m_s[0]:g}-{r.trim_range_m_s[1]:g}" for r in flyable
    ))  # fmt: skip
    print("  rows by answer: " + ", ".join(f"{k} {v}" for k, v in sorted(by_reason.items())))
    if args.verify:
        verify(flyable, args.altitude)


def verify(flyable: list, altitude_m: float) -> None:
    """FGTrim each table-driven flyable row at the low end, middle and high end of its range."""
    from uav_jsbsim.backends.jsbsim_backend import EarthOptions, JSBSimBackend
    from uav_jsbsim.errors import TrimError

    print("| aircraft | listed range (m/s) | FGTrim at low / middle / high |")
    print("|---|---|---|")
    for r in flyable:
        if r.kind != "table":
            continue  # the parametric Aerosonde is trimmed by the project's own trim (its tests)
        lo, hi = r.trim_range_m_s
        b = JSBSimBackend(1, aircraft=r.name, earth=EarthOptions(h_ref_m=altitude_m))
        marks = []
        for v in (lo, 0.5 * (lo + hi), hi):
            try:
                marks.append("yes" if b.fleet_trim(v, 0.0).throttle <= 1.0 else "no (throttle)")
            except TrimError as exc:
                marks.append(f"no ({str(exc)[:40]})")
        print(f"| {r.name} | {lo:g}-{hi:g} | {' / '.join(marks)} |")


def _timed_out(res, name: str) -> bool:
    from uav_jsbsim.analysis.fleet_survey import TIMED_OUT

    return next(r for r in res.rows if r.name == name).reason.startswith(TIMED_OUT)


if __name__ == "__main__":
    main()
