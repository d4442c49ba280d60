"""DRofACN experiments of the thesis's §6.2, each one ``acn sweep NAME``.

Every point is one discrete-event run (``acn sim``) of the scenario the thesis describes;
runs go to a pool of worker processes (one per core). ``--quick`` shrinks the grid of points,
the area (100 m, rates scaled with it) and the simulated span so a sweep finishes in well
under a minute — a smoke test, not a result.

Every point runs with both DRofACN profiles, the default (``robust``, issue 12) and the
thesis's Alg. 2–6 (``thesis``), drawn on the same axes; where the thesis gives numbers (its
text, Table 6.2) they are drawn too, as stars.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np

from acn_mw.config.scenario import ScenarioConfig
from acn_mw.progress import Progress
from acn_mw.sim.experiments.common import (Experiment, line_plot, markdown_table, read_csv, run_pool, write_csv,
                                           write_markdown)

METRICS = ("tar", "detection_time_mean_s", "captures_per_target", "load", "imaging_quality_mean")
PROFILES = ("robust", "thesis")
"""The DRofACN profiles every sweep compares: the default and the thesis's (``drofacn.profile``)."""


def _run(scenario_json: str) -> dict:
    from acn_mw.sim.simulation import simulate

    report = simulate(ScenarioConfig.model_validate_json(scenario_json))
    return {k: report[k] for k in ("targets", "observed", *METRICS, "duplicate_captures", "wall_seconds")}


QUICK_AREA = 100.0


def _span(quick: bool) -> dict:
    if quick:
        return {"duration_s": 150.0, "warmup_s": 50.0, "area_m": QUICK_AREA}
    return {"duration_s": 800.0, "warmup_s": 200.0}


def _rate(rate: float, quick: bool) -> float:
    """Quick runs keep the ToI density of the 250 m area on the smaller one."""
    return rate * QUICK_AREA / 250.0 if quick else rate


def _with_profiles(points: list[tuple[dict, ScenarioConfig]],
                   profiles: tuple[str, ...] = PROFILES) -> list[tuple[dict, ScenarioConfig]]:
    """Each point once per profile of ``profiles``, labelled ``profile``."""
    out = []
    for profile in profiles:
        for labels, scenario in points:
            data = scenario.model_dump()
            data["drofacn"] = {**data["drofacn"], "profile": profile}
            out.append(({**labels, "profile": profile}, ScenarioConfig.model_validate(data)))
    return out


def _journal(out: Path, name: str) -> Path:
    """Where a sweep's finished runs are kept until its files are written (:func:`run_pool`):
    ``acn sweep`` run again after an interruption skips them."""
    out.mkdir(parents=True, exist_ok=True)
    return out / f".{name}.runs.jsonl"


def _sweep(name: str, points: list[tuple[dict, ScenarioConfig]], journal: Path) -> list[dict]:
    """Run every scenario; rows are the point's labels followed by its metrics."""
    progress = Progress(len(points), name, " runs")
    results = run_pool(_run, [s.model_dump_json() for _, s in points], progress, journal=journal)
    progress.close()
    return [{**labels, **result} for (labels, _), result in zip(points, results)]


def _series(rows: list[dict], group: tuple[str, ...], x: str, y: str) -> dict[str, tuple[list, list]]:
    out: dict[str, tuple[list, list]] = {}
    for row in rows:
        label = ", ".join(f"{key} {row[key]}" for key in group)
        xs, ys = out.setdefault(label, ([], []))
        xs.append(row[x])
        ys.append(row[y])
    return out


Reference = dict[str, dict[str, tuple[list[float], list[float]]]]
"""metric → {label: (xs, ys)}: what the thesis reports, drawn as points on the same axes."""


def _experiment(name: str, title: str, thesis: str, points: Callable[[bool, int], list[tuple[dict, ScenarioConfig]]],
                group: tuple[str, ...], x: str, xlabel: str, plots: tuple[tuple[str, str], ...],
                reference: Reference | None = None) -> Experiment:
    def write(out: Path, rows: list[dict], note: str) -> list[Path]:
        figures = [line_plot(out / f"{name}-{metric}.png", _series(rows, (*group, "profile"), x, metric), xlabel,
                             label, f"{title}: {label}", reference=(reference or {}).get(metric))
                   for metric, label in plots]
        body = "Runs of `acn sim`" + note + ".\n\n" + markdown_table(rows)
        return [write_markdown(out / f"{name}.md", title, thesis, body, figures), *figures]

    def run(out: Path, quick: bool, seed: int, profiles: tuple[str, ...] = PROFILES) -> list[Path]:
        # one journal per choice of profiles: a run of the other profile does not end this one's
        journal = _journal(out, name if profiles == PROFILES else f"{name}.{'+'.join(profiles)}")
        rows = _sweep(name, _with_profiles(points(quick, seed), profiles), journal)
        note = " (quick mode: short runs, few points)" if quick else ""
        kept = [row for row in _earlier_rows(out) if row["profile"] not in profiles]
        if kept:
            rows = sorted(kept + rows, key=lambda row: PROFILES.index(row["profile"]))
            note += (f" (the {', '.join(sorted({row['profile'] for row in kept}))} profile's rows are kept from the "
                     f"earlier {name}.csv; this run made the {', '.join(profiles)} rows)")
        written = [write_csv(out / f"{name}.csv", rows), *write(out, rows, note)]
        journal.unlink(missing_ok=True)
        return written

    def _earlier_rows(out: Path) -> list[dict]:
        """The rows of ``out``'s CSV, labelled with their profile (runs made before the sweeps had a
        profile column used the thesis's)."""
        path = out / f"{name}.csv"
        return [{**row, "profile": row.get("profile", "thesis")} for row in read_csv(path)] if path.is_file() else []

    def replot(out: Path) -> list[Path]:
        rows = read_csv(out / f"{name}.csv")
        note = ""
        if rows and "profile" not in rows[0]:
            rows = _earlier_rows(out)
            note = (" (redrawn by `acn sweep --from-csv` from runs made before the sweeps had a profile column: the "
                    "thesis's profile)")
        return write(out, rows, note)

    return Experiment(title, run, replot, PROFILES)


def _scalability(quick: bool, seed: int):
    grids, rates = ((2, 4, 6), (1.0, 5.0)) if quick else ((2, 4, 6, 8, 10), (0.5, 1.0, 5.0, 10.0, 15.0, 27.5))
    return [({"grid": n, "cameras": n * n, "rate": r}, ScenarioConfig(grid=n, rate=_rate(r, quick), seed=seed, **_span(quick)))
            for r in rates for n in grids]


def _c2c_loss(quick: bool, seed: int):
    grids, losses = ((2, 4), (0.0, 1.0)) if quick else ((2, 3, 4, 6), (0.0, 0.25, 0.5, 0.75, 0.9, 1.0))
    return [({"grid": n, "loss_c2c": p}, ScenarioConfig(grid=n, rate=_rate(6.0, quick), loss_c2c=p, seed=seed, **_span(quick)))
            for n in grids for p in losses]


def _perceiver_loss(quick: bool, seed: int):
    grids, losses = ((2, 4), (0.0, 0.9)) if quick else ((2, 3, 4, 6), (0.0, 0.25, 0.5, 0.75, 0.9, 1.0))
    return [({"grid": n, "loss_perceiver": p},
             ScenarioConfig(grid=n, rate=_rate(6.0, quick), loss_perceiver=p, seed=seed, **_span(quick)))
            for n in grids for p in losses]


def _localization(quick: bool, seed: int):
    grids, errors = ((2, 4), (0.0, 1.0)) if quick else ((2, 3, 4, 6), (0.0, 0.1, 0.2, 0.5, 1.0))
    points = [({"grid": n, "trajectory": "straight", "loc_error_m": h},
               ScenarioConfig(grid=n, rate=_rate(6.0, quick), loc_error_m=h, seed=seed, **_span(quick)))
              for n in grids for h in errors]
    points += [({"grid": n, "trajectory": "parabolic", "loc_error_m": 0.0},
                ScenarioConfig(grid=n, rate=_rate(6.0, quick), trajectory="parabolic", seed=seed, **_span(quick)))
               for n in grids]
    return points


def _target_speed(quick: bool, seed: int, sensing: float):
    grids, speeds = ((2, 4), (1.5, 15.0)) if quick else ((2, 4, 6, 10), (0.5, 1.5, 5.0, 7.0, 15.0, 20.0, 25.0, 35.0))
    return [({"grid": n, "target_speed_m_s": v},
             ScenarioConfig(grid=n, rate=_rate(1.0, quick), target_speed_m_s=v, sensing_factor=sensing, seed=seed, **_span(quick)))
            for n in grids for v in speeds]


def _enra(quick: bool, seed: int):
    grids, spreads = ((3,), (2.5, QUICK_AREA)) if quick else ((2, 3, 4, 5, 6), (2.5, 12.0, 25.0, 75.0, 125.0, 250.0))
    return [({"grid": n, "spread_m": w, "enra": on},
             ScenarioConfig(grid=n, rate=_rate(6.0, quick), spread_m=w, enra={"enabled": on}, seed=seed, **_span(quick)))
            for on in (False, True) for n in grids for w in spreads]


TABLE_6_2 = {0.5: (0.979781, 6.1686), 1.5: (0.953780, 6.1937), 5.0: (0.846782, 6.6133), 7.0: (0.796277, 7.4134),
             15.0: (0.616986, 6.3644), 20.0: (0.477547, 6.0576), 25.0: (0.311684, 5.7385), 30.0: (0.141184, 5.3744),
             35.0: (0.054181, 4.9492)}
"""Table 6.2 (§6.2.5): target speed (m/s) → (TAR, mean detection time s), 100 cameras, 1 ToI/s, sensing 5·a_r."""

EXPERIMENTS = {
    "scalability": _experiment(
        "scalability", "TAR and detection time over system size and ToI rate",
        "Fig. 6.3 / 6.4 (§6.2.2): TAR up to 0.8 needs cameras in proportion to the rate, TAR > 0.9 far more; "
        "10×10 at 15 ToIs/s reaches TAR ≥ 0.90 with a mean detection time below 10 s.",
        _scalability, ("rate",), "cameras", "cameras",
        (("tar", "TAR"), ("detection_time_mean_s", "detection time (s)"), ("load", "load (Fig. 6.5)"),
         ("imaging_quality_mean", "imaging quality (Fig. 6.6)")),
        {"tar": {"thesis: TAR 0.9 with 50 cameras at 10 ToIs/s, 100 at 15": ([50, 100], [0.90, 0.90])},
         "detection_time_mean_s": {"thesis: 10 s with 50 cameras at 5 ToIs/s, 80 at 10, 100 at 15":
                                   ([50, 80, 100], [10.0, 10.0, 10.0])}}),
    "packet-loss": _experiment(
        "packet-loss", "Camera-to-camera packet loss",
        "Fig. 6.9 (§6.2.3): 100 % loss lowers TAR by about 10 % up to 9 cameras and 20 % at 36; 2.11 captures per "
        "ToI at 100 % loss.",
        _c2c_loss, ("grid",), "loss_c2c", "camera-to-camera loss", (("tar", "TAR"), ("captures_per_target", "captures per ToI")),
        {"captures_per_target": {"thesis: 2.11 captures per ToI at 100 % loss": ([1.0], [2.11])}}),
    "perceiver-loss": _experiment(
        "perceiver-loss", "Perceiver-to-camera packet loss",
        "Fig. 6.10 (§6.2.3): 90 % loss leaves 70 % of the loss-free TAR; 100 % leaves none.",
        _perceiver_loss, ("grid",), "loss_perceiver", "perceiver loss", (("tar", "TAR"),)),
    "localization": _experiment(
        "localization", "Perceiver localization error and parabolic paths",
        "Fig. 6.11 / 6.12 (§6.2.4): up to 20 cm error hardly matters; 1 m halves TAR at 36 cameras; parabolic "
        "paths cost about as much as a 50 cm error.",
        _localization, ("grid", "trajectory"), "loc_error_m", "localization error h (m)", (("tar", "TAR"), ("detection_time_mean_s", "detection time (s)"))),
    "target-speed": _experiment(
        "target-speed", "Target speed, sensing range 2·a_r",
        "Fig. 6.13 (§6.2.5): above ~8 m/s more cameras stop helping; above 20 m/s they hurt.",
        lambda q, s: _target_speed(q, s, 2.0), ("grid",), "target_speed_m_s", "target speed (m/s)", (("tar", "TAR"),)),
    "target-speed-5ar": _experiment(
        "target-speed-5ar", "Target speed, sensing range 5·a_r",
        "Fig. 6.14 / 6.15, Table 6.2 (§6.2.5): 100 cameras at 1 ToI/s: TAR 95.4 % at 1.5 m/s, 61.7 % at 15 m/s, "
        "5.4 % at 35 m/s; detection 6.2 ± 1.3 s at 1.5 m/s.",
        lambda q, s: _target_speed(q, s, 5.0), ("grid",), "target_speed_m_s", "target speed (m/s)",
        (("tar", "TAR"), ("detection_time_mean_s", "detection time (s)")),
        {"tar": {"thesis, Table 6.2 (100 cameras)": (list(TABLE_6_2), [v[0] for v in TABLE_6_2.values()])},
         "detection_time_mean_s": {"thesis, Table 6.2 (100 cameras)": (list(TABLE_6_2),
                                                                       [v[1] for v in TABLE_6_2.values()])}}),
    "enra": _experiment(
        "enra", "ENRA over the spread of the trajectories",
        "Fig. 6.16 / 6.17 (§6.2.6): at 6 ToIs/s ENRA raises TAR markedly for spreads of 2.5 … 12 m, little above "
        "75 m; odd grids (3×3, 5×5) gain most.",
        _enra, ("grid", "enra"), "spread_m", "spread (m)", (("tar", "TAR"),)),
}


# --- Theorem 2 as a property: random loss-free scenarios, every duplicate counted ------------

THEOREM2_RUNS, THEOREM2_QUICK_RUNS = 300, 12


def theorem2_scenario(rng: np.random.Generator, seed: int, quick: bool = False, grid: int | None = None,
                      enra: bool | None = None, trajectory: str | None = None,
                      duration_s: float | None = None) -> ScenarioConfig:
    """One random loss-free scenario (issue 12): grids 2–7 (odd and even), ENRA on and off with
    narrow or wide entry bands, straight and parabolic paths, localization error 0–1 m, slow to
    fast targets, loads from light to well past saturation (the ToI rate grows with the grid
    side, so the load per camera is the same at any size for the same ``per_side``). ``grid``,
    ``enra``, ``trajectory`` and ``duration_s`` fix what they name (the draws are made anyway,
    so the rest of the scenario is the same)."""
    n = int(rng.integers(2, 8))
    a_r = float(rng.choice([10.0, 12.5, 20.0]))
    per_side = float(np.exp(rng.uniform(np.log(0.05), np.log(4.0))))  # 1.5: the headline's load
    with_enra = bool(rng.random() < 0.5)
    band = rng.random() < 0.7
    band_share = float(rng.random())
    path = str(rng.choice(["straight", "parabolic"]))
    loc_error = 0.0 if rng.random() < 0.3 else round(float(rng.uniform(0.0, 1.0)), 2)
    speed = 1.5 if rng.random() < 0.7 else round(float(rng.uniform(0.5, 7.0)), 1)
    sensing = float(rng.choice([2.0, 5.0]))
    n = n if grid is None else grid
    with_enra = with_enra if enra is None else enra
    area = 2 * n * a_r
    spread = round(2.5 + band_share * (area - 2.5), 1) if with_enra and band else None
    duration = duration_s if duration_s is not None else 100.0 if quick else 200.0
    return ScenarioConfig(
        grid=n, area_m=area, rate=round(per_side * n * 12.5 / a_r, 3), seed=seed,
        duration_s=duration, warmup_s=duration / 5, enra={"enabled": with_enra}, spread_m=spread,
        trajectory=path if trajectory is None else trajectory, loc_error_m=loc_error,
        target_speed_m_s=speed, sensing_factor=sensing)


def duplicates_of(scenario: ScenarioConfig) -> dict:
    """Run ``scenario``; count targets captured more than once — all of them, warm-up included."""
    from acn_mw.sim.simulation import Simulation

    sim = Simulation(scenario)
    report = sim.run()
    twice = sum(1 for caps in sim.metrics.successes.values() if len(caps) > 1)
    return {"targets": report["targets"], "tar": report["tar"], "duplicate_captures": report["duplicate_captures"],
            "captured_twice_any": twice, "wall_seconds": report["wall_seconds"]}


def _theorem2_run(scenario_json: str) -> dict:
    return duplicates_of(ScenarioConfig.model_validate_json(scenario_json))


def sim_command(s: ScenarioConfig) -> str:
    """The ``acn sim`` command line of ``s`` (the flags that differ from the defaults)."""
    from acn_mw.config.flags import SCENARIO_FLAGS

    base = ScenarioConfig()
    parts = ["acn sim"]
    for flag, (field, *_rest) in SCENARIO_FLAGS.items():
        value = getattr(s, field)
        if value != getattr(base, field):
            parts.append(f"{flag} {value}x{value}" if field == "grid" else f"{flag} {value:g}"
                         if isinstance(value, float) else f"{flag} {value}")
    if s.enra.enabled:
        parts.append("--enra")
    for section in ("drofacn", "quality", "camera", "timers", "mapping"):
        ours, theirs = getattr(s, section).model_dump(), getattr(base, section).model_dump()
        parts += [f"--set {section}.{k}={json.dumps(v)}" for k, v in ours.items() if v != theirs[k]]
    for field in ("camera_acceleration_m_s2", "perceiver_rate_hz", "transmission_factor", "parabola_bend"):
        if getattr(s, field) != getattr(base, field):
            parts.append(f"--set {field}={getattr(s, field):g}")
    return " ".join(parts)


def _theorem2(out: Path, quick: bool, seed: int) -> list[Path]:
    rng = np.random.default_rng(seed)
    count = THEOREM2_QUICK_RUNS if quick else THEOREM2_RUNS
    scenarios = [theorem2_scenario(rng, int(rng.integers(0, 2**31)), quick) for _ in range(count)]
    progress = Progress(len(scenarios), "theorem2", " runs")
    journal = _journal(out, "theorem2")
    results = run_pool(_theorem2_run, [s.model_dump_json() for s in scenarios], progress, journal=journal)
    progress.close()
    rows = [{"run": k, "grid": s.grid, "area_m": s.area_m, "rate": s.rate, "enra": s.enra.enabled,
             "spread_m": s.spread_m if s.spread_m is not None else "", "trajectory": s.trajectory,
             "loc_error_m": s.loc_error_m, "target_speed_m_s": s.target_speed_m_s,
             "sensing_factor": s.sensing_factor, "seed": s.seed, **r}
            for k, (s, r) in enumerate(zip(scenarios, results))]
    total = sum(r["captured_twice_any"] for r in rows)
    worst = max(range(len(rows)), key=lambda k: (rows[k]["captured_twice_any"], -k))
    files = [write_csv(out / "theorem2.csv", rows)]
    lines = [f"{len(rows)} random loss-free scenarios (seed {seed}): **{total}** targets captured more than once "
             f"(goal 0); {sum(1 for r in rows if r['captured_twice_any'])} scenarios with any."]
    if total:
        lines.append(f"\nWorst ({rows[worst]['captured_twice_any']}): `{sim_command(scenarios[worst])}`")
    print("\n".join(lines))
    body = "\n".join(lines) + "\n\n" + markdown_table(rows)
    files.append(write_markdown(out / "theorem2.md", "Theorem 2 over random loss-free scenarios",
                                "Theorem 2 (§5.2.5): without message loss no target is captured twice.", body))
    journal.unlink(missing_ok=True)
    return files


EXPERIMENTS["theorem2"] = Experiment(
    "Theorem 2 over a few hundred random loss-free scenarios: duplicate captures (goal 0), the worst one's command",
    _theorem2)


# --- Figs. 6.7 / 6.8: the targets missed, by how far they were from the exit when they became salient ---

UNOBSERVED_GRID = 4
"""16 cameras, as the thesis's Figs. 6.7 / 6.8."""
UNOBSERVED_RATES = {"low": 0.5, "overload": 5.0}
"""ToIs/s on the 250 m area: 16 cameras are lightly loaded at 0.5 (thesis profile load 0.26) and
saturated at 5 (load 0.97; docs/experiments/drofacn/scalability.csv)."""
UNOBSERVED_BIN_M = 10.0


def _unobserved_run(scenario_json: str) -> dict:
    """One run, and per counted target: its path length from where it became salient to its
    exit, whether it was captured, and whether any camera could have captured it at all (the
    reachability bound of :mod:`acn_mw.sim.oracle`)."""
    from acn_mw.sim.oracle import reachability_bound
    from acn_mw.sim.simulation import Simulation

    scenario = ScenarioConfig.model_validate_json(scenario_json)
    sim = Simulation(scenario)
    report = sim.run()
    tg = sim.targets
    counted = np.flatnonzero((tg.salient >= scenario.warmup_s) & (tg.exit <= scenario.duration_s))
    reach = reachability_bound(scenario)
    if not np.array_equal(reach["counted_ids"], counted):
        raise RuntimeError("the reachability bound counted other targets than the run")
    return {"tar": report["tar"], "load": report["load"], "duplicate_captures": report["duplicate_captures"],
            "distance_m": (tg.speed[counted] * (tg.exit[counted] - tg.salient[counted])).tolist(),
            "observed": [bool(sim.metrics.successes.get(int(i))) for i in counted.tolist()],
            "reachable": reach["reachable_mask"].tolist()}


def _unobserved(out: Path, quick: bool, seed: int) -> list[Path]:
    labelled = [({"load_case": case, "rate": _rate(rate, quick)},
                 ScenarioConfig(grid=UNOBSERVED_GRID, rate=_rate(rate, quick), seed=seed, **_span(quick)))
                for case, rate in UNOBSERVED_RATES.items()]
    points = _with_profiles(labelled)
    progress = Progress(len(points), "unobserved", " runs")
    journal = _journal(out, "unobserved")
    results = run_pool(_unobserved_run, [s.model_dump_json() for _, s in points], progress, journal=journal)
    progress.close()
    a_r = points[0][1].actuation_radius_m
    top = max(max(r["distance_m"], default=0.0) for r in results)
    edges = np.arange(0.0, top + UNOBSERVED_BIN_M, UNOBSERVED_BIN_M)
    rows, summary, figures = [], [], []
    for case in UNOBSERVED_RATES:
        series: dict[str, tuple[list, list]] = {}
        for (labels, _), r in zip(points, results):
            if labels["load_case"] != case:
                continue
            d = np.asarray(r["distance_m"])
            missed, unreachable = ~np.asarray(r["observed"], dtype=bool), ~np.asarray(r["reachable"], dtype=bool)
            counts = [np.histogram(d[mask], bins=edges)[0] for mask in (np.ones_like(missed), missed, unreachable)]
            centres = ((edges[:-1] + edges[1:]) / 2).tolist()
            series[f"unobserved, profile {labels['profile']}"] = (centres, counts[1].tolist())
            series["no camera could capture (any policy misses)"] = (centres, counts[2].tolist())
            for k, centre in enumerate(centres):
                rows.append({**labels, "distance_from_m": float(edges[k]), "distance_to_m": float(edges[k + 1]),
                             "targets": int(counts[0][k]), "unobserved": int(counts[1][k]),
                             "unreachable": int(counts[2][k])})
            near = d <= a_r
            summary.append({**labels, "targets": int(d.size), "tar": r["tar"], "load": r["load"],
                            "duplicate_captures": r["duplicate_captures"], "unobserved": int(missed.sum()),
                            "unobserved_within_a_r": int((missed & near).sum()),
                            "unreachable": int(unreachable.sum())})
        figure = "6.7" if case == "low" else "6.8"
        rate = UNOBSERVED_RATES[case]
        figures.append(line_plot(
            out / f"unobserved-{case}.png", series, "distance to the exit when salient (m)", "targets",
            f"Fig. {figure}: unobserved targets, 16 cameras, {_rate(rate, quick):g} ToIs/s ({case})",
            vlines={f"a_r = {a_r:g} m (thesis: misses within ≈ 30 m)": a_r}))
    files = [write_csv(out / "unobserved.csv", rows)]
    body = ("Runs of `acn sim`" + (" (quick mode: short runs, 100 m area)" if quick else "") +
            f"; distances in {UNOBSERVED_BIN_M:g} m bins along the path. *unreachable*: targets for which no camera "
            "of the grid has Q > q_min from inside its actuation range at any instant after the first request "
            "(`acn bound`'s reachability bound), which no policy could capture.\n\n" + markdown_table(summary) +
            "\n" + markdown_table(rows))
    files.append(write_markdown(
        out / "unobserved.md", "Unobserved targets by their distance to the exit when they became salient",
        "Figs. 6.7 / 6.8 (§6.2.2): with 16 cameras at a low rate only targets that become salient about 30 m "
        "(a_r) before leaving are missed; overloaded, the misses and their distances grow strongly.",
        body, figures))
    journal.unlink(missing_ok=True)
    return files + figures


EXPERIMENTS["unobserved"] = Experiment(
    "Figs. 6.7/6.8: unobserved targets by distance to the exit when salient, 16 cameras, low and overloaded rate",
    _unobserved)
