"""The bottom followers of Figs. 20 and 21 over seeded random sea bottoms, judged by the paper's
claims for Fig. 21 (section 7.4: no collision, inside the tube, no oscillation after abrupt
changes).

Each profile comes from the project's generator (``plant.seabed.random_segments``: breaks from
-100 to +70 deg, slopes within +-55 deg). The switching follower flies Fig. 21's file (3 m/s,
y_d = 50 m, sigma = 2 m, tube +-10 m), the cost-function follower Fig. 20's (y_d = 10 m, tube
+-5 m). Every figure is computed from the run's recorded timeseries by ``criteria``.

``python scripts/random_profiles.py --docs`` writes the table into docs/random-profiles.md.
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "architecture" / "paper"
FILES = {"switching": PAPER / "fig21_varying_switching.yaml", "cost_function": PAPER / "fig20_varying_costfn.yaml"}
SEEDS = tuple(range(10))

#: the targets for the switching follower (Fig. 21's claims made measurable)
INSIDE_MIN = 0.85  # inside the tube at least this share of the time after the initial settling
RATE_RUN_MAX = 2.0  # s: the pitch-rate demand never sits at its bound longer than this in a row
RMS_MAX = 5.0  # m: settled rms altitude error


def seabed(seed: int) -> dict[str, Any]:
    """The random profile of ``seed``: breaks within [-100, +70] deg, slopes within +-55 deg."""
    return {
        "start": ["0 m", "600 m"],
        "random": {"seed": seed, "length": "1100 m", "max_break": "70 deg", "min_break": "-100 deg", "max_slope": "55 deg"},
    }


def architecture(kind: str, seed: int | None, params: dict[str, Any] | None = None) -> Any:
    """The validated architecture of follower ``kind`` over profile ``seed`` (None: the file's)."""
    import simparc

    d = yaml.safe_load(FILES[kind].read_text(encoding="utf-8"))
    if seed is not None:
        d["plant"]["params"]["seabed"] = seabed(seed)
    if params:
        next(t for t in d["tasks"] if t["name"] == "task_function")["params"].update(params)
    return simparc.loads(yaml.safe_dump(d), name=f"{kind}_{seed}")


def longest_run(mask: np.ndarray, dt: float) -> float:
    """The longest time (s) ``mask`` stays true in a row, samples ``dt`` apart."""
    best = cur = 0
    for m in mask:
        cur = cur + 1 if m else 0
        best = max(best, cur)
    return best * dt


def criteria(result: Any, q_max_deg: float = 10.0, settle: float = 20.0) -> dict[str, Any]:
    """The measured figures of a run, from its recorded timeseries: collision, the share of the
    time after ``settle`` s inside y_d +- tube, the settled rms and max altitude error, and the
    longest time the pitch-rate demand q_d (``task_function.w_d[1]``) sits at its bound."""
    if result.summary.get("incomplete"):
        raise RuntimeError(f"the run stopped early: {result.summary['incomplete']['reason']}")
    c = result.summary["control"]
    ts = result.timeseries
    t = ts["t"] / 1e9
    dt = float(np.median(np.diff(t)))
    settled = t >= settle
    err = ts["altitude"] - c["y_d"]
    e = err[settled & np.isfinite(err)]
    qd = np.degrees(ts["task_function.w_d[1]"])
    return {
        "collided": bool(c["collided"]),
        "inside": float(np.mean(np.abs(e) <= c["tube"])) if e.size else 0.0,
        "rms": float(np.sqrt(np.mean(e * e))) if e.size else float("nan"),
        "max": float(np.max(np.abs(e))) if e.size else float("nan"),
        "rate_run": longest_run(np.abs(qd) >= q_max_deg * (1 - 1e-6), dt),
        "min_altitude": float(c["min_altitude"]),
    }


def run(kind: str, seed: int | None, params: dict[str, Any] | None = None) -> dict[str, Any]:
    """Simulate follower ``kind`` over profile ``seed`` and return its ``criteria``."""
    import simparc

    return criteria(simparc.simulate(architecture(kind, seed, params)))


def verdict(m: dict[str, Any]) -> list[str]:
    """The targets a switching run misses (empty: all met)."""
    out = []
    if m["collided"]:
        out.append("collision")
    if m["inside"] < INSIDE_MIN:
        out.append(f"inside {100 * m['inside']:.0f} % < {100 * INSIDE_MIN:.0f} %")
    if m["rate_run"] > RATE_RUN_MAX:
        out.append(f"q_d at its bound {m['rate_run']:.1f} s > {RATE_RUN_MAX:g} s")
    if m["rms"] > RMS_MAX:
        out.append(f"rms {m['rms']:.1f} m > {RMS_MAX:g} m")
    return out


def table(results: dict[tuple[str, int | None], dict[str, Any]]) -> str:
    """The Markdown table of per-profile results."""
    lines = [
        "| profile | switching (y_d 50 +- 10 m): collision | inside | settled rms | max error | q_d at bound | targets missed | cost function (y_d 10 +- 5 m): collision | inside | settled rms |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for seed in SEEDS:
        s = results[("switching", seed)]
        c = results[("cost_function", seed)]
        missed = "; ".join(verdict(s)) or "none"
        lines.append(
            f"| {seed} | {'yes' if s['collided'] else 'no'} | {100 * s['inside']:.1f} % | {s['rms']:.2f} m | {s['max']:.1f} m | {s['rate_run']:.1f} s | {missed} "
            f"| {'yes' if c['collided'] else 'no'} | {100 * c['inside']:.1f} % | {c['rms']:.2f} m |"
        )
    return "\n".join(lines) + "\n"


#: the estimates of the contour task's dE/dt compared (``dedt`` of the switching follower)
DEDT_MODES = ("map", "estimate", "none")


def dedt_table(results: dict[tuple[str, int | None], dict[str, Any]]) -> str:
    """The Markdown table comparing the switching follower's dE/dt estimates over Fig. 21's
    profile and the ten random ones."""
    lines = [
        "| dedt | Fig. 21: inside | rms | q_d at bound | random: collisions | inside (worst) | rms (mean / worst) | q_d at bound (worst) | profiles missing a target |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for mode in DEDT_MODES:
        f = results[(mode, None)]
        rs = [results[(mode, s)] for s in SEEDS]
        lines.append(
            f"| `{mode}` | {100 * f['inside']:.1f} % | {f['rms']:.2f} m | {f['rate_run']:.1f} s "
            f"| {sum(r['collided'] for r in rs)} | {100 * min(r['inside'] for r in rs):.1f} % "
            f"| {np.mean([r['rms'] for r in rs]):.2f} / {max(r['rms'] for r in rs):.2f} m "
            f"| {max(r['rate_run'] for r in rs):.1f} s | {sum(bool(verdict(r)) for r in rs)} of {len(rs)} |"
        )
    return "\n".join(lines) + "\n"


def _run_dedt(mode: str, seed: int | None) -> dict[str, Any]:
    return run("switching", seed, None if mode == "map" else {"dedt": mode})


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--docs", action="store_true", help="write docs/random-profiles.md")
    ap.add_argument("-j", type=int, default=2, help="parallel runs")
    args = ap.parse_args()
    keys = [(k, s) for k in FILES for s in SEEDS]
    dkeys = [(m, s) for m in DEDT_MODES for s in (None, *SEEDS)]
    with ProcessPoolExecutor(args.j) as pool:
        results = dict(zip(keys, pool.map(run, [k for k, _ in keys], [s for _, s in keys])))
        dedt = dict(zip(dkeys, pool.map(_run_dedt, [m for m, _ in dkeys], [s for _, s in dkeys])))
    text = table(results)
    dtext = dedt_table(dedt)
    print(text)
    print(dtext)
    if args.docs:
        head = (
            "# Bottom following over random profiles\n\n"
            "Written by `python scripts/random_profiles.py --docs`; checked by `tests/test_random_profiles.py` (slow).\n\n"
            "Ten seeded profiles of the project's generator (`plant.seabed.random_segments`: breaks from -100 to +70 deg, "
            "slopes within +-55 deg, 3 m/s, sigma = 2 m). The switching follower flies Fig. 21's file (y_d = 50 m, tube "
            "+-10 m), the cost-function follower Fig. 20's (y_d = 10 m, tube +-5 m). Every figure comes from the run's "
            "timeseries, after the first 20 s: the share of the time inside the tube, the rms and largest altitude error, "
            "and the longest time the pitch-rate demand sits at its 10 deg/s bound. The switching follower's targets: no "
            f"collision, inside >= {100 * INSIDE_MIN:.0f} %, q_d at its bound <= {RATE_RUN_MAX:g} s in a row, rms <= {RMS_MAX:g} m.\n\n"
        )
        dhead = (
            "\n## The contour task's dE/dt\n\n"
            "The term dE/dt of eq. 35 (the bottom's motion seen by the rays) estimated three ways, the switching follower "
            "otherwise as in Fig. 21's file: `map` (the default) the surge's share of the range change over the mapped "
            "straight run under the vehicle; `estimate` a Kalman filter on the task error (a constant-velocity model after "
            "Santos & Chaumette 1992, `dedt_noise`, `dedt_accel`); `none` zero, as the paper's Fig. 21 leaves it.\n\n"
        )
        (ROOT / "docs" / "random-profiles.md").write_text(head + text + dhead + dtext, encoding="utf-8")


if __name__ == "__main__":
    main()
