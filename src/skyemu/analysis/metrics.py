"""Run metrics: what ``summary.json`` holds (per vehicle and for the fleet)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from skyemu.sim.simulation import Simulation

J_PER_WH = 3600.0


def run_summary(sim: Simulation) -> dict[str, Any]:
    """Summary of a (finished or running) simulation.

    Per vehicle: distance flown (m), max speed (m/s), final battery (%), energy (Wh), collisions, and time
    (s) and energy (Wh) per task label. Fleet: totals, the real-time pacing statistics when paced.
    """
    st = sim.state
    model = sim.model
    led = sim.ledger
    vehicles: dict[str, Any] = {}
    for i, v in enumerate(model.vehicles):
        drone = i < model.n_drones
        vehicles[v.name] = {
            "kind": v.kind,
            "start_pad": v.pad,
            "distance_m": round(float(led.distance_m[i]), 3),
            "max_speed_m_s": round(float(led.max_speed[i]), 3),
            "final_battery_pct": round(float(st.soc[i] * 100), 3) if drone else None,
            "energy_wh": round(float(st.energy_used_j[i]) / J_PER_WH, 4) if drone else 0.0,
            "collisions": int(st.collisions[i]),
            "final_task": st.task_names[st.task[i]],
            "task_time_s": {k: round(x, 3) for k, x in led.task_time_s[i].items() if x > 0},
            "task_energy_wh": {k: round(x / J_PER_WH, 5) for k, x in led.task_energy_j[i].items() if x > 0},
        }
    out: dict[str, Any] = {
        "scenario": sim.scenario.name,
        "seed": sim.scenario.seed,
        "t_end_s": round(sim.t, 6),
        "duration_s": sim.duration,
        "completed": not sim.interrupted and sim.t >= sim.duration - 1e-9,
        "interrupted": sim.interrupted,
        "n_vehicles": model.n,
        "collisions": int(st.collisions.sum()),
        "battery_cutoffs": sum(1 for e in sim.events if e["event"] == "battery_cutoff"),
        "vehicles": vehicles,
    }
    if sim.pacer is not None:
        out["realtime"] = sim.pacer.stats()
    return out
