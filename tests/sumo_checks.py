"""SUMO experiments run in a fresh process each (called through conftest.in_fresh_process)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from rhcsumo.output.metrics import accumulate_state_distance
from rhcsumo.sim.adapter import SumoAdapter
from rhcsumo.sim.files import parse_tripinfo, sumo_command, write_fleet_routes
from rhcsumo.sim.states import TaxiState


def _start(net: Path, folder: Path, taxis: dict[str, str]) -> SumoAdapter:
    routes = folder / "fleet.rou.xml"
    write_fleet_routes(routes, list(taxis), list(taxis.values()), 0, 4, 10, 30)
    command = sumo_command(net, [routes], 1, 0, 3600, 1.0, folder, [])
    return SumoAdapter(command, list(taxis))


def reposition_experiment(net: Path, folder: Path) -> dict[str, Any]:
    """Park a taxi, send it across the grid, then retarget another one while it drives."""
    out: dict[str, Any] = {}
    with _start(net, folder, {"a": "A0A1", "b": "E4E3"}) as sim:
        for _ in range(5):
            sim.step()
        before = sim.snapshot()
        out["route_m"] = sim.route_length_m("A0A1", "D3D4")
        out["ok"] = sim.reposition("a", "D3D4", 100.0)
        states = []
        for _ in range(300):
            sim.step()
            snap = sim.snapshot()
            states.append(int(snap.state[0]))
        after = sim.snapshot()
        out["states_seen"] = sorted(set(states))
        out["edge_after"] = after.edge[0]
        out["driven_m"] = float(after.odometer_m[0] - before.odometer_m[0])
        out["speed_after"] = float(after.speed_mps[0])
        # retarget while driving: the first target is dropped, the second one reached
        sim.reposition("b", "A0A1", 100.0)
        for _ in range(20):
            sim.step()
        out["retarget_ok"] = sim.reposition("b", "E1E2", 100.0)
        for _ in range(300):
            sim.step()
        out["b_edge"] = sim.snapshot().edge[1]
    return out


def ride_experiment(net: Path, folder: Path) -> dict[str, Any]:
    """One request, dispatched through the API; follow states, odometers and reservations."""
    totals = np.zeros((1, 4))
    history: list[tuple[float, int, list[int]]] = []
    with _start(net, folder, {"t": "C2C3"}) as sim:
        sim.step()
        prev = sim.snapshot()
        sim.add_request("p", "B1B2", 50.0, "A3A4", depart_s=5.0)
        dispatched = False
        for _ in range(600):
            sim.step()
            snap = sim.snapshot()
            accumulate_state_distance(totals, prev.state, prev.odometer_m, snap.odometer_m)
            prev = snap
            res = sim.reservations(0)
            history.append((snap.time_s, int(snap.state[0]), [int(r.state) for r in res]))
            if res and not dispatched:
                dispatched = sim.dispatch("t", res[0].id)
        final_odometer = float(prev.odometer_m[0])
    tripinfo = parse_tripinfo(folder / "tripinfo.xml")
    return {
        "totals_m": totals[0].tolist(),
        "odometer_m": final_odometer,
        "history": history,
        "tripinfo": tripinfo,
        "vacant_at_end": history[-1][1] == TaxiState.VACANT,
    }


def rhc_failure_experiment(scenario_path: Path, run_dir: Path) -> dict[str, Any]:
    """A grid run of ``rhc`` whose every solve fails (forced): the run must go on."""
    from rhcsumo.config.loading import load_scenario
    from rhcsumo.control.rhc import lp
    from rhcsumo.errors import SolveError
    from rhcsumo.experiment.run import run_dispatcher

    def fail(self: Any, *args: Any, **kwargs: Any) -> Any:
        raise SolveError("forced failure for the test")

    lp.Optimizer.solve = fail  # this process only
    scenario = load_scenario(scenario_path)
    return run_dispatcher(scenario, "rhc", scenario.network.path, run_dir)


def numerical_failure_experiment(scenario_path: Path, run_dir: Path) -> dict[str, Any]:
    """A grid run of ``rhc`` whose solver fails numerically at every solve (cvxpy's
    SolverError, forced): each step falls back, is counted as numerical, and the run goes on."""
    import cvxpy as cp

    from rhcsumo.config.loading import load_scenario
    from rhcsumo.experiment.run import run_dispatcher

    def fail(self: Any, *args: Any, **kwargs: Any) -> Any:
        raise cp.error.SolverError("forced numerical failure for the test")

    cp.Problem.solve = fail  # this process only
    scenario = load_scenario(scenario_path)
    return run_dispatcher(scenario, "rhc", scenario.network.path, run_dir)


def sumo_error_experiment(scenario_path: Path, run_dir: Path, fail_at_s: float) -> dict[str, Any]:
    """A grid run in which SUMO raises an error at ``fail_at_s`` (forced, as a crashed SUMO or a
    TraCI error would): the run must end ``failed`` with every record up to then on disk."""
    from rhcsumo.config.loading import load_scenario
    from rhcsumo.errors import SimulationError
    from rhcsumo.experiment.run import run_dispatcher
    from rhcsumo.sim import adapter

    step = adapter.SumoAdapter.step

    def failing_step(self: Any) -> None:
        if self.time_s >= fail_at_s:
            raise SimulationError(f"SUMO failed at t={fail_at_s:g}: forced for the test")
        step(self)

    adapter.SumoAdapter.step = failing_step  # this process only
    scenario = load_scenario(scenario_path)
    label = scenario.dispatchers[0].name or scenario.dispatchers[0].kind
    return run_dispatcher(scenario, label, scenario.network.path, run_dir)


def grid_run(scenario_path: Path, run_dir: Path, label: str, read_every_step: bool) -> None:
    """A grid run of dispatcher ``label``; with ``read_every_step`` the adapter reads every taxi
    at every step (the polling the event-driven harness replaced), for comparison."""
    from rhcsumo.config.loading import load_scenario
    from rhcsumo.experiment.run import run_dispatcher

    if read_every_step:
        original = SumoAdapter.snapshot
        SumoAdapter.snapshot = lambda self, full=True: original(self, True)  # this process only
    scenario = load_scenario(scenario_path)
    run_dispatcher(scenario, label, scenario.network.path, run_dir)


def meso_reposition_experiment(net: Path, folder: Path) -> dict[str, Any]:
    """Under meso a reposition is refused (SUMO cannot resume an idle taxi there) and the
    simulation goes on."""
    routes = folder / "fleet.rou.xml"
    write_fleet_routes(routes, ["a"], ["A0A1"], 0, 4, 10, 30)
    command = sumo_command(net, [routes], 1, 0, 3600, 1.0, folder, [], model="meso")
    with SumoAdapter(command, ["a"]) as sim:
        for _ in range(5):
            sim.step()
        ok = sim.reposition("a", "D3D4", 50.0)
        for _ in range(100):
            sim.step()
        snap = sim.snapshot()
        return {"ok": ok, "state": int(snap.state[0]), "time": sim.time_s}
