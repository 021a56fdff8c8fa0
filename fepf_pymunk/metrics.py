"""One summary per run, as a JSON-ready dict and as a short table for people."""

from __future__ import annotations

import math

import numpy as np

from fepf_pymunk.simulation import Flight


def _num(x: float, digits: int = 3) -> float | None:
    x = float(x)
    return None if math.isnan(x) or math.isinf(x) else round(x, digits)


def time_to_goal(arrival_time: np.ndarray) -> tuple[float, float]:
    """Makespan (the last arrival) and flowtime (the sum of the arrival times) [s]; NaN
    unless every UAV arrived (a flight that leaves a UAV out has neither)."""
    t = np.asarray(arrival_time, dtype=float)
    if len(t) == 0 or np.isnan(t).any():
        return float("nan"), float("nan")
    return float(t.max()), float(t.sum())


def summarize(flight: Flight) -> dict:
    world = flight.world
    names = [u.name for u in world.uavs]
    per_contacts = np.zeros(len(names), dtype=int)
    for c in flight.contacts:
        per_contacts[c.a_index] += 1
        if c.b_index >= 0:
            per_contacts[c.b_index] += 1
    reached = ~np.isnan(flight.arrival_time)
    seps = flight.min_separation
    makespan, flowtime = time_to_goal(flight.arrival_time)
    uavs = [{
        "name": name,
        "reached": bool(reached[i]),
        "time_to_goal_s": _num(flight.arrival_time[i]),
        "path_length_m": _num(flight.path_length[i]),
        "min_separation_m": _num(seps[i]),
        "collisions": int(per_contacts[i]),
        "threshold_violations": int(flight.threshold_violations[i]),
        "out_of_region": sum(1 for e in flight.exits if e.index == i),
    } for i, name in enumerate(names)]
    summary = {
        "world": world.name,
        "controller": flight.controller,
        "seed": flight.seed,
        "sim_time_s": _num(flight.sim_time),
        "steps": flight.steps,
        "all_reached": bool(reached.all()),
        "arrived": int(reached.sum()),
        "makespan_s": _num(makespan),
        "flowtime_s": _num(flowtime),
        "total_path_length_m": _num(flight.path_length.sum()),  # every UAV's, arrived or not
        "arrived_path_length_m": _num(flight.path_length[reached].sum()),  # the arrived UAVs' only
        "min_separation_m": _num(np.nanmin(seps)) if np.isfinite(seps).any() else None,
        "collisions": len(flight.contacts),
        "threshold_m": _num(flight.threshold),
        "threshold_reading": flight.threshold_reading,
        "threshold_violations": int(flight.threshold_violations.sum()),
        "out_of_region": len(flight.exits),
        "wall_seconds": _num(flight.wall_seconds),
        "gave_up": flight.gave_up,
        "uavs": uavs,
        "contacts": [{"time_s": _num(c.time), "a": c.a, "b": c.b} for c in flight.contacts],
        "exits": [{"time_s": _num(e.time), "uav": e.uav} for e in flight.exits],
    }
    return summary


def table(summary: dict) -> str:
    """A short human summary: one row per UAV and a totals line."""
    def fmt(v, spec):
        text = "-" if v is None else format(v, spec)
        width = int(spec.split(".")[0]) if spec[0].isdigit() else 0
        return text.rjust(width)
    rows = [f"world {summary['world']!r}, controller {summary['controller']!r}: "
            f"{summary['steps']} steps, {fmt(summary['sim_time_s'], '.2f')} s simulated",
            f"{'UAV':<12} {'reached':>7} {'t_goal[s]':>9} {'path[m]':>9} {'min_sep[m]':>10} {'contacts':>8} "
            f"{'<tau':>5}"]
    for u in summary["uavs"]:
        rows.append(f"{u['name']:<12} {('yes' if u['reached'] else 'NO'):>7} {fmt(u['time_to_goal_s'], '9.2f')} "
                    f"{fmt(u['path_length_m'], '9.2f')} {fmt(u['min_separation_m'], '10.2f')} {u['collisions']:>8d} "
                    f"{u['threshold_violations']:>5d}")
    rows.append(f"{'total':<12} {('all' if summary['all_reached'] else 'NOT all'):>7} "
                f"{fmt(summary['makespan_s'], '9.2f')} "
                f"{fmt(summary['total_path_length_m'], '9.2f')} {fmt(summary['min_separation_m'], '10.2f')} "
                f"{summary['collisions']:>8d} {summary['threshold_violations']:>5d}   "
                f"out of region: {summary['out_of_region']}; tau = {fmt(summary['threshold_m'], '.2f')} m "
                f"({summary['threshold_reading']})")
    rows.append(f"{'':<12} makespan (last arrival) {fmt(summary['makespan_s'], '.2f')} s, flowtime (sum of arrival "
                f"times) {fmt(summary['flowtime_s'], '.2f')} s; {summary['arrived']}/{len(summary['uavs'])} arrived")
    missing = len(summary["uavs"]) - summary["arrived"]
    if missing:
        rows.append(f"{'':<12} the path total includes the {missing} UAV{'s' * (missing > 1)} that did not arrive; "
                    f"the {summary['arrived']} that did flew {fmt(summary.get('arrived_path_length_m'), '.2f')} m")
    return "\n".join(rows)
