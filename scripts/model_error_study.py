"""Model-error study: DI(-MPC) and the classical baseline when the model is wrong.

The paper's future work names the uncertainty of the aerodynamic coefficients.
Dynamic inversion cancels the aircraft's dynamics with its onboard model, so
it is the controller that can suffer from a wrong model; the classical PID
baseline has no model, only gains tuned on the nominal aircraft. Two ways to
be wrong are flown:

``onboard``  ``aircraft.onboard_overrides``: the controller's model is off,
             the aircraft is nominal. The classical baseline is untouched by
             construction (it reads no model); it is flown once, nominal.
``truth``    ``aircraft.truth_overrides``: the aircraft is off, every
             controller keeps its nominal design (the DI model, the PID gains).
             This is the fair comparison. (JSBSim takes coefficient overrides
             only; a truth mass change is flown on the twin, or refused.)

Perturbations: each of Cm_alpha, Cm_q, Cm_de, Cl_p, Cl_da, Cn_beta, Cn_dr
scaled by 0.8 and 1.2, the mass by 0.9 and 1.1, and all of them at once
(both signs). For each: the attitude mission's tracking ISE (phi, theta,
beta summed, rad^2 s) for DI-MPC (``attitude_di_mpc``), DI-P
(``attitude_di``, the paper's inner P loop) and the classical baseline, and
the formation mission's margins with its own controller (DI + MPC): closest
approach to the obstacle centre, smallest member distance, largest slot error
while any member is within the trigger distance, final slot error, largest
waypoint miss. A case "breaks" when a run does not complete, when the
attitude ISE is more than twice the nominal one or the steady error leaves
the 0.01 rad band, or when a formation margin misses its target (clearance
>= 60 m, separation >= 35 m, slot error <= 25 m during avoidance and <= 1 m
at the end, waypoint passes within 25 m).

    python scripts/model_error_study.py --out runs/model_error            # everything (~1 h on 2 cores)
    python scripts/model_error_study.py --out runs/me --quick             # Cm_alpha, Cl_p, mass only
    python scripts/model_error_study.py --out runs/me --no-formation      # attitude only (minutes)
    python scripts/model_error_study.py --out runs/me --no-attitude --where onboard   # formation only
    python scripts/model_error_study.py --out runs/me_ah --no-attitude --only "nominal,Cm_alpha -20%" \
        --formation-set guidance.altitude_hold=true       # with the altitude PI in the guidance

``--controllers`` flies the formation mission instead with four controllers side by side (the
aircraft off, every controller on its nominal design): DI-MPC, DI-MPC with the integral action
(``ki_rate_1_s2 = 50``), the classical PI rate loops and INDI-MPC (``indi_mpc``, which needs only
the control effectiveness), for Cm_alpha, Cm_de, Cm_q, Cl_da, Cl_p, Cn_beta and Cn_r at +-30 % and
the mass +20 %, all in the flown aircraft (JSBSim takes the mass through a rewritten aircraft file).
``--docs`` writes its table into ``docs/controllers.md`` between its markers:

    python scripts/model_error_study.py --out runs/me_ctl --controllers --docs

Writes ``<out>/model_error.md`` (the tables) and ``<out>/model_error.json``. Runs already in
``<out>`` (a ``summary.json`` from an earlier, stopped study) are read, not flown again.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from uav_jsbsim.mission import load_mission
from uav_jsbsim.model.params import load_params
from uav_jsbsim.sim.runner import run_mission

ROOT = Path(__file__).resolve().parents[1]
ATTITUDE = ROOT / "missions" / "attitude_hold.toml"
FORMATION = ROOT / "missions" / "formation_obstacle.toml"
COEFFICIENTS = ("Cm_alpha", "Cm_q", "Cm_de", "Cl_p", "Cl_da", "Cn_beta", "Cn_dr")
ATTITUDE_KINDS = ("attitude_di_mpc", "attitude_di", "classical")
#: targets of the formation margins (issue: paper's formation claims)
CLEARANCE_MIN_M, SEPARATION_MIN_M, SLOT_AVOID_MAX_M, SLOT_FINAL_MAX_M, WP_MISS_MAX_M = (
    60.0,
    35.0,
    25.0,
    1.0,
    25.0,
)
ISE_BREAK_RATIO, BAND_RAD = 2.0, 0.01
#: ``--controllers``: the derivatives at +-30 %, the mass +20 % (the INDI issue's cases)
CONTROLLER_COEFFICIENTS = ("Cm_alpha", "Cm_de", "Cm_q", "Cl_da", "Cl_p", "Cn_beta", "Cn_r")
#: ``--controllers``: the formation's controllers, each a label and its overrides
FORMATION_CONTROLLERS = (
    ("DI-MPC", ("controller.kind=di_mpc",)),
    ("DI-MPC + integral", ("controller.kind=di_mpc", "controller.gains.ki_rate_1_s2=50.0")),
    ("classical", ("controller.kind=classical_rate",)),
    ("INDI-MPC", ("controller.kind=indi_mpc",)),
)
DOCS_PAGE = ROOT / "docs" / "controllers.md"
DOCS_BEGIN, DOCS_END = "<!-- model-error-controllers: begin -->", "<!-- model-error-controllers: end -->"


@dataclass(frozen=True)
class Case:
    """One perturbation: a label and the scale factor of each changed parameter."""

    label: str
    scales: tuple[tuple[str, float], ...]

    def overrides(self) -> dict[str, float]:
        params = load_params("aerosonde")
        out = {}
        for name, scale in self.scales:
            nominal = params.mass_kg if name == "mass_kg" else params.coef[name]
            out[name] = nominal * scale
        return out


def cases(quick: bool) -> list[Case]:
    names = ("Cm_alpha", "Cl_p") if quick else COEFFICIENTS
    out = [Case("nominal", ())]
    for name in names:
        for scale in (0.8, 1.2):
            out.append(Case(f"{name} {scale - 1:+.0%}", ((name, scale),)))
    for scale in (0.9, 1.1):
        out.append(Case(f"mass {scale - 1:+.0%}", (("mass_kg", scale),)))
    if not quick:
        for sign in (-1, 1):
            scales = (*((n, 1 + 0.2 * sign) for n in COEFFICIENTS), ("mass_kg", 1 + 0.1 * sign))
            pm = "+" if sign > 0 else "-"
            out.append(Case(f"all {pm}20 % / mass {pm}10 %", scales))
    return out


def controller_cases() -> list[Case]:
    """``--controllers``: nominal, each of :data:`CONTROLLER_COEFFICIENTS` at 0.7 and 1.3, the mass at 1.2."""
    out = [Case("nominal", ())]
    for name in CONTROLLER_COEFFICIENTS:
        out += [Case(f"{name} {scale - 1:+.0%}", ((name, scale),)) for scale in (0.7, 1.3)]
    return [*out, Case("mass +20%", (("mass_kg", 1.2),))]


def _sets(where: str, case: Case, backend: str) -> list[str]:
    table = "onboard_overrides" if where == "onboard" else "truth_overrides"
    sets = [f"sim.backend={backend}", "logging.plots=false"]
    sets += [f"aircraft.{table}.{k}={v!r}" for k, v in case.overrides().items()]
    return sets


def _done(out: str) -> bool:
    """A run folder that already holds a finished run (the study resumes where it stopped)."""
    path = Path(out) / "summary.json"
    return path.exists() and json.loads(path.read_text()).get("status") != "interrupted"


def fly_attitude(args: tuple[str, str, Case, str, str]) -> dict:
    where, kind, case, backend, out = args
    if where == "truth" and backend == "jsbsim" and any(n == "mass_kg" for n, _ in case.scales):
        backend = "twin"  # JSBSim takes coefficient overrides only
    sets = [*_sets(where, case, backend), f"controller.kind={kind}", "compare.controllers=[]"]
    if not _done(out):
        run_mission(load_mission(ATTITUDE, sets), out, progress=False, plots=False)
    s = json.loads((Path(out) / "summary.json").read_text())
    att = s.get("attitude", {})
    ise = sum(att[a]["ise_rad2_s"] for a in ("phi", "theta", "beta")) if att else float("nan")
    steady = max(att[a]["steady_error_rad"] for a in ("phi", "theta", "beta")) if att else float("nan")
    return {"where": where, "kind": kind, "case": case.label, "backend": backend, "status": s["status"],
            "ise_rad2_s": ise, "steady_error_rad": steady}  # fmt: skip


def formation_margins(out: str, obstacle: np.ndarray, trigger_m: float) -> dict:
    s = json.loads((Path(out) / "summary.json").read_text())
    m = s["metrics"]
    log = pd.read_csv(Path(out) / "log.csv")
    d = np.linalg.norm(log[["x_m", "y_m", "z_m"]].to_numpy() - obstacle, axis=1)
    near = pd.Series(d, index=log.t_s).groupby(level=0).min()
    window = near.index[near < trigger_m]
    fol = log[log.member != log.member.min()]
    in_win = fol[fol.t_s.isin(window)]
    return {
        "status": s["status"],
        "clearance_m": min(r[0]["min_clearance_m"] for r in m["obstacles"]["per_member"].values()),
        "separation_m": m["separation"]["min_distance_m"],
        "slot_avoid_m": float(in_win.slot_err_m.max()) if len(in_win) else float("nan"),
        "slot_final_m": max(v["final_m"] for v in m["formation"].values()),
        "wp_miss_m": max(w["miss_distance_m"] for ws in m["waypoints"].values() for w in ws),
    }


def fly_formation(args: tuple[str, Case, str, str, tuple[str, ...]]) -> dict:
    where, case, backend, out, extra = args
    if where == "truth" and backend == "jsbsim" and any(n == "mass_kg" for n, _ in case.scales):
        backend = "twin"
    mission = load_mission(FORMATION, [*_sets(where, case, backend), *extra])
    if not _done(out):
        run_mission(mission, out, progress=False, plots=False)
    obstacle = np.asarray(mission.obstacles[0].position_m, dtype=float)
    fp = mission.formation  # the [formation] table (a dict today, FormationParams once typed)
    trigger = float(fp.get("obstacle_trigger_m", 250.0) if isinstance(fp, dict) else fp.obstacle_trigger_m)
    return {
        "where": where,
        "case": case.label,
        "backend": backend,
        **formation_margins(out, obstacle, trigger),
    }


def fly_controller(args: tuple[str, Case, str, str]) -> dict:
    """One formation run of ``--controllers``: the aircraft off by ``case``, the controller ``label``."""
    label, case, backend, out = args
    sets = dict(FORMATION_CONTROLLERS)[label]
    mission = load_mission(FORMATION, [*_sets("truth", case, backend), *sets])
    if not _done(out):
        run_mission(mission, out, progress=False, plots=False)
    obstacle = np.asarray(mission.obstacles[0].position_m, dtype=float)
    fp = mission.formation
    trigger = float(fp.get("obstacle_trigger_m", 250.0) if isinstance(fp, dict) else fp.obstacle_trigger_m)
    return {"controller": label, "case": case.label, **formation_margins(out, obstacle, trigger)}


def controllers_markdown(rows: list[dict], backend: str) -> str:
    """The ``--controllers`` table: one row per case, one column per controller."""
    labels = [lab for lab, _ in FORMATION_CONTROLLERS if any(r["controller"] == lab for r in rows)]
    lines = [
        f"Formation mission (`missions/formation_obstacle.toml`) on {backend}, the flown aircraft off, "
        "every controller on its nominal design. Each cell: clearance, separation, slot error in the "
        "avoidance / at the end, worst waypoint pass; **bold**: a margin missed (clearance >= 60 m, "
        "separation >= 35 m, slot error <= 25 m in the avoidance and <= 1 m at the end, every waypoint "
        "within 25 m). Generated by `python scripts/model_error_study.py --controllers --docs`.",
        "",
        "| aircraft off by | " + " | ".join(labels) + " |",
        "|---|" + "---|" * len(labels),
    ]
    held, flown = dict.fromkeys(labels, 0), dict.fromkeys(labels, 0)
    cases_seen = list(dict.fromkeys(r["case"] for r in rows))
    for case in cases_seen:
        cells = []
        for lab in labels:
            r = next((r for r in rows if r["controller"] == lab and r["case"] == case), None)
            if r is None:
                cells.append("-")
                continue
            broken = formation_breaks(r)
            held[lab] += not broken
            flown[lab] += 1
            # no slot error in the avoidance: no member ever came within the trigger distance
            avoid = f"{r['slot_avoid_m']:.1f}" if np.isfinite(r["slot_avoid_m"]) else "(never near)"
            text = (f"{r['clearance_m']:.0f} m, {r['separation_m']:.1f} m, {avoid} / "
                    f"{r['slot_final_m']:.2f} m, {r['wp_miss_m']:.1f} m")  # fmt: skip
            cells.append(f"**{text}: {', '.join(broken)}**" if broken else text)
        lines.append(f"| {case} | " + " | ".join(cells) + " |")
    lines.append(
        "| every margin held | " + " | ".join(f"{held[lab]} of {flown[lab]}" for lab in labels) + " |"
    )
    return "\n".join(lines) + "\n"


def write_docs_table(text: str, page: Path = DOCS_PAGE) -> None:
    """Replace the block between :data:`DOCS_BEGIN` and :data:`DOCS_END` of ``page`` by ``text``."""
    doc = page.read_text()
    head, sep, rest = doc.partition(DOCS_BEGIN)
    _, sep2, tail = rest.partition(DOCS_END)
    if not sep or not sep2:
        raise SystemExit(f"{page} has no {DOCS_BEGIN} ... {DOCS_END} block")
    page.write_text(f"{head}{DOCS_BEGIN}\n{text}{DOCS_END}{tail}")


def attitude_breaks(row: dict, nominal_ise: float) -> list[str]:
    why = []
    if row["status"] != "completed":
        why.append(row["status"])
    if np.isfinite(nominal_ise) and row["ise_rad2_s"] > ISE_BREAK_RATIO * nominal_ise:
        why.append(f"ISE x{row['ise_rad2_s'] / nominal_ise:.1f}")
    if not row["steady_error_rad"] <= BAND_RAD:
        why.append("steady error > 0.01 rad")
    return why


def formation_breaks(row: dict) -> list[str]:
    why = [] if row["status"] == "completed" else [row["status"]]
    checks = (
        (row["clearance_m"] >= CLEARANCE_MIN_M, "clearance"),
        (row["separation_m"] >= SEPARATION_MIN_M, "separation"),
        (row["slot_avoid_m"] <= SLOT_AVOID_MAX_M, "slot error in avoidance"),
        (row["slot_final_m"] <= SLOT_FINAL_MAX_M, "final slot error"),
        (row["wp_miss_m"] <= WP_MISS_MAX_M, "waypoint miss"),
    )
    return why + [name for ok, name in checks if not ok]


def markdown(att: list[dict], form: list[dict], backend: str) -> str:
    lines = [
        "# Model-error study",
        "",
        f"Backend {backend} (truth mass changes on the twin). Generated by `scripts/model_error_study.py`.",
        "ISE: phi + theta + beta after the steps (rad^2 s). Breaks: run not completed, ISE > 2x nominal,",
        "steady error > 0.01 rad; formation: clearance < 60 m, separation < 35 m, slot error > 25 m in the",
        "avoidance or > 1 m at the end, a waypoint passed farther than 25 m.",
    ]
    for where in ("onboard", "truth"):
        rows = [r for r in att if r["where"] == where]
        if not rows:
            continue
        kinds = [k for k in ATTITUDE_KINDS if any(r["kind"] == k for r in rows)]
        nominal = {
            k: next((r["ise_rad2_s"] for r in rows if r["kind"] == k and r["case"] == "nominal"), np.nan)
            for k in kinds
        }
        lines += ["", f"## Attitude mission, {where} model off", "",
                  "| case | " + " | ".join(f"{k} ISE" for k in kinds) + " | breaks |",
                  "|---|" + "---|" * (len(kinds) + 1)]  # fmt: skip
        for label in dict.fromkeys(r["case"] for r in rows):
            cells, broken = [], []
            on = {r["backend"] for r in rows if r["case"] == label} - {backend}
            for k in kinds:
                r = next((r for r in rows if r["kind"] == k and r["case"] == label), None)
                if r is None:
                    cells.append("(no model: as nominal)")
                    continue
                cells.append(f"{r['ise_rad2_s']:.3e}")
                broken += [f"{k}: {w}" for w in attitude_breaks(r, nominal[k])]
            shown = f"{label} ({', '.join(sorted(on))})" if on else label
            lines.append(f"| {shown} | " + " | ".join(cells) + f" | {'; '.join(broken) or '-'} |")
    for where in ("onboard", "truth"):
        rows = [r for r in form if r["where"] == where]
        if not rows:
            continue
        title = f"## Formation mission, {where} model off (DI + MPC unless --formation-set says otherwise)"
        lines += ["", title, "",
                  "| case | clearance (m) | separation (m) | slot error in avoidance (m) "
                  "| final slot error (m) | worst waypoint pass (m) | breaks |",
                  "|---|---|---|---|---|---|---|"]  # fmt: skip
        for r in rows:
            breaks = ", ".join(formation_breaks(r)) or "-"
            shown = r["case"] if r["backend"] == backend else f"{r['case']} ({r['backend']})"
            lines.append(
                f"| {shown} | {r['clearance_m']:.1f} | {r['separation_m']:.1f} | {r['slot_avoid_m']:.1f} "
                f"| {r['slot_final_m']:.2f} | {r['wp_miss_m']:.2f} | {breaks} |"
            )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawTextHelpFormatter
    )
    ap.add_argument("--out", required=True, help="output folder")
    ap.add_argument(
        "--backend", choices=("jsbsim", "twin"), default="jsbsim", help="backend (default: jsbsim)"
    )
    ap.add_argument("--where", choices=("onboard", "truth", "both"), default="both",
                    help="which model is off (default: both)")  # fmt: skip
    ap.add_argument("--quick", action="store_true", help="Cm_alpha, Cl_p and mass only")
    ap.add_argument("--no-formation", action="store_true", help="skip the formation mission (the long part)")
    ap.add_argument("--no-attitude", action="store_true", help="skip the attitude mission")
    ap.add_argument("--only", default="", help="comma-separated case labels to fly (default: all)")
    ap.add_argument("--formation-set", action="append", default=[], metavar="KEY=VALUE",
                    help="an override for the formation runs, e.g. guidance.altitude_hold=true")  # fmt: skip
    ap.add_argument("--workers", type=int, default=1, help="parallel runs (default: 1)")
    ap.add_argument(
        "--controllers",
        action="store_true",
        help="the formation with DI-MPC, DI-MPC + integral, classical and INDI-MPC, +-30 %% cases",
    )
    ap.add_argument(
        "--docs", action="store_true", help="with --controllers: write the table into docs/controllers.md"
    )
    ap.add_argument(
        "--table-only",
        action="store_true",
        help="with --controllers: rebuild the table from <out>/model_error_controllers.json, fly nothing",
    )
    ap.add_argument(
        "--kinds",
        default="",
        help="with --controllers: comma-separated controller labels "
        "(default: all of " + ", ".join(lab for lab, _ in FORMATION_CONTROLLERS) + ")",
    )
    args = ap.parse_args(argv)
    if args.workers < 1:
        ap.error("--workers must be >= 1")
    os.environ.setdefault("JSBSIM_DEBUG", "0")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.controllers:
        return controllers_study(args, out)
    wheres = ("onboard", "truth") if args.where == "both" else (args.where,)
    todo_att, todo_form = [], []
    for where in wheres:
        only = {c.strip() for c in args.only.split(",") if c.strip()}
        for case in cases(args.quick):
            if only and case.label not in only:
                continue
            slug = f"{where}_{case.label}".replace(" ", "_").replace("%", "pc").replace("/", "_")
            for kind in () if args.no_attitude else ATTITUDE_KINDS:
                if kind == "classical" and where == "onboard" and case.label != "nominal":
                    continue  # the classical controller reads no model
                todo_att.append((where, kind, case, args.backend, str(out / "attitude" / f"{slug}_{kind}")))
            if not args.no_formation:
                extra = tuple(args.formation_set)
                todo_form.append((where, case, args.backend, str(out / "formation" / slug), extra))
    with ProcessPoolExecutor(max_workers=args.workers) as ex:
        att = list(ex.map(fly_attitude, todo_att))
        form = list(ex.map(fly_formation, todo_form))
    (out / "model_error.json").write_text(json.dumps({"attitude": att, "formation": form}, indent=2))
    text = markdown(att, form, args.backend)
    if args.formation_set:
        text += f"\nFormation runs with {', '.join(args.formation_set)}.\n"
    (out / "model_error.md").write_text(text)
    print(text)
    return 0


def _earlier_rows(out: Path, flown: set[tuple[str, str]]) -> list[dict]:
    """Rows of an earlier ``--controllers`` call into ``out`` not flown now (another ``--kinds``)."""
    path = out / "model_error_controllers.json"
    if not path.exists():
        return []
    return [r for r in json.loads(path.read_text()) if (r["controller"], r["case"]) not in flown]


def controllers_study(args: argparse.Namespace, out: Path) -> int:
    """``--controllers``: fly the cases with each controller, write the table (and the docs' copy)."""
    if args.table_only:
        rows = _earlier_rows(out, set())
        if not rows:
            raise SystemExit(
                f"--table-only: no {out / 'model_error_controllers.json'} to build the table from"
            )
        return _write_controllers(rows, out, args)
    only = {c.strip() for c in args.only.split(",") if c.strip()}
    kinds = {c.strip() for c in args.kinds.split(",") if c.strip()}
    unknown = kinds - {lab for lab, _ in FORMATION_CONTROLLERS}
    if unknown:
        raise SystemExit(f"--kinds: unknown controller label(s) {', '.join(sorted(unknown))}")
    todo = []
    for case in controller_cases():
        if only and case.label not in only:
            continue
        slug = case.label.replace(" ", "_").replace("%", "pc")
        for label, _ in FORMATION_CONTROLLERS:
            if kinds and label not in kinds:
                continue
            name = label.replace(" ", "").replace("+", "_").lower()
            todo.append((label, case, args.backend, str(out / "controllers" / f"{slug}_{name}")))
    with ProcessPoolExecutor(max_workers=args.workers) as ex:
        rows = list(ex.map(fly_controller, todo))
    rows += _earlier_rows(out, {(r["controller"], r["case"]) for r in rows})
    order = {lab: k for k, (lab, _) in enumerate(FORMATION_CONTROLLERS)}
    cases_order = {c.label: k for k, c in enumerate(controller_cases())}
    rows.sort(key=lambda r: (cases_order.get(r["case"], 99), order.get(r["controller"], 99)))
    return _write_controllers(rows, out, args)


def _write_controllers(rows: list[dict], out: Path, args: argparse.Namespace) -> int:
    """Write the rows (json), their table (md; and the docs' copy with ``--docs``), print the table."""
    (out / "model_error_controllers.json").write_text(json.dumps(rows, indent=2))
    text = controllers_markdown(rows, args.backend)
    (out / "model_error_controllers.md").write_text(text)
    if args.docs:
        write_docs_table(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
