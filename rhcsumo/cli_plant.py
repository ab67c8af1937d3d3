"""The command line of the plant: ``build-network`` (a SUMO network from OpenStreetMap) and
``calibrate`` (the plant held against the traces and fitted to them, docs/calibration.md).
The handlers import what they need when they run, so the CLI starts fast."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

from rhcsumo.network.speeds import SPEED_HELP, SPEED_LIMIT_NAMES


def add_plant_commands(commands: argparse._SubParsersAction) -> None:
    build = commands.add_parser(
        "build-network",
        help="turn an OpenStreetMap extract into a SUMO network that taxis can use everywhere",
    )
    build.add_argument("osm_file", metavar="OSM_FILE", help="OpenStreetMap extract (.osm)")
    build.add_argument(
        "--out", required=True, metavar="DIR", help="folder for NAME.net.xml.gz and the report"
    )
    build.add_argument("--name", default=None, help="network name (default: the OSM file's stem)")
    build.add_argument(
        "--speed-limits",
        default="none",
        choices=SPEED_LIMIT_NAMES,
        help=SPEED_HELP,
    )
    calibrate = commands.add_parser(
        "calibrate",
        help="hold the plant against the traces, lever by lever, and fit what remains "
        "(a calibration YAML; resumes what is done)",
    )
    calibrate.add_argument("calibration", metavar="CALIBRATION_YAML")
    calibrate.add_argument(
        "--jobs", "-j", type=int, default=None, help="runs at once (default: CPUs)"
    )
    calibrate.add_argument("--no-progress", action="store_true", help="do not show progress")


def _build_network(args: argparse.Namespace) -> int:
    from rhcsumo.files import output_folder
    from rhcsumo.network.osm import REPORT_FILE, build_network

    output_folder(Path(args.out), "--out")
    report = build_network(args.osm_file, args.out, name=args.name, speed_limits=args.speed_limits)
    for line in report.lines():
        print(line)
    size_mb = Path(report.network_path).stat().st_size / 1e6
    print(f"network: {report.network_path} ({size_mb:.1f} MB)")
    print(f"report: {Path(args.out) / REPORT_FILE}")
    return 0


def _calibrate(args: argparse.Namespace) -> int:
    from rhcsumo.experiment.calibration import run_calibration

    return run_calibration(args.calibration, args.jobs, show_progress=not args.no_progress)


PLANT_HANDLERS: dict[str, Callable[[argparse.Namespace], int]] = {
    "build-network": _build_network,
    "calibrate": _calibrate,
}
