"""SUMO's own refusals, found before any run starts: ``simulation.sumo_options`` and ``gui``.

Three checks, in order, each a one-line :class:`~rhcsumo.errors.ConfigError` naming the
option:

1. options rhcsumo sets itself from the scenario (``--begin``, ``--net-file``, ...), and options
   that make SUMO print and exit instead of simulating (``--help``, ``--version``,
   ``--save-configuration``, a configuration file);
2. ``gui: true`` without a display (neither ``DISPLAY`` nor ``WAYLAND_DISPLAY`` is set);
3. the options as SUMO reads them: the ``sumo`` binary (not libsumo, so nothing of a run's
   process is touched) loads the run's network with them for one step, in the folder the
   command runs in (where a run resolves their relative paths),
   and any ``Error:`` line it prints is the message. An unknown option, a value of the wrong
   type, a file that is not there or an output that cannot be written is found in about a
   second (sf-north's network loads in 0.9 s).
"""

from __future__ import annotations

import os
import subprocess
import tempfile
from pathlib import Path

from rhcsumo.errors import ConfigError, clip
from rhcsumo.sim.sumo_home import ensure_sumo_home, sumo_binary

KEY = "simulation.sumo_options"
# Options the harness sets from the scenario; giving them again makes SUMO refuse the command
# line (or, for the dispatch algorithm, silently dispatch twice).
SET_BY_RHCSUMO = {
    "--net-file": "network", "-n": "network",
    "--route-files": "the fleet and requests", "-r": "the fleet and requests",
    "--seed": "simulation.seed",
    "--begin": "simulation.begin_s", "-b": "simulation.begin_s",
    "--end": "simulation.end_s", "-e": "simulation.end_s",
    "--step-length": "simulation.step_length_s",
    "--tripinfo-output": "the run folder", "--tripinfo-output.write-unfinished": "the run folder",
    "--log": "the run folder", "-l": "the run folder",
    "--device.taxi.dispatch-algorithm": "the dispatcher (SUMO's own: kind sumo-greedy)",
    "--mesosim": "simulation.model",
}  # fmt: skip
# Options that make SUMO do something else than simulate the run.
NOT_A_RUN = {
    "--help": "prints the help",
    "-?": "prints the help",
    "--version": "prints the version",
    "-V": "prints the version",
    "--save-configuration": "writes a configuration file",
    "-C": "writes a configuration file",
    "--save-template": "writes a template",
    "--save-schema": "writes a schema",
    "--save-commented": "writes a configuration file",
    "--configuration-file": "reads the whole run from a configuration file",
    "-c": "reads the whole run from a configuration file",
    "--remote-port": "waits for a TraCI client",
    "--num-clients": "waits for TraCI clients",
}
CHECK_TIMEOUT_S = 120


def _option_names(options: list[str]) -> list[str]:
    """The option names among the items (``--x=1`` is ``--x``)."""
    return [item.split("=", 1)[0] for item in options if item.startswith("-")]


def check_static(options: list[str], gui: bool) -> None:
    """Checks 1 and 2 (no SUMO needed)."""
    if any("\0" in item for item in options):
        raise ConfigError(f"{KEY}: an option holds a NUL character")
    for name in _option_names(options):
        if name in SET_BY_RHCSUMO:
            raise ConfigError(
                f"{KEY}: {name} is set by rhcsumo from {SET_BY_RHCSUMO[name]}; remove it"
            )
        if name in NOT_A_RUN:
            raise ConfigError(
                f"{KEY}: {name} {NOT_A_RUN[name]} instead of simulating the run; remove it"
            )
    if gui and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise ConfigError(
            "simulation.gui: true needs a display, and neither DISPLAY nor WAYLAND_DISPLAY is "
            "set; run with gui: false (or --set simulation.gui=false)"
        )


def check_with_sumo(
    options: list[str], network_file: Path, begin_s: float, step_length_s: float
) -> None:
    """Check 3: SUMO loads the network with the options for one step; ConfigError with SUMO's
    first ``Error:`` line if it refuses."""
    ensure_sumo_home()
    command = [
        sumo_binary("sumo"),
        "--net-file",
        str(network_file),
        "--begin",
        f"{begin_s:g}",
        "--end",
        f"{begin_s + step_length_s:g}",
        "--step-length",
        f"{step_length_s:g}",
        "--no-step-log",
        "true",
        *options,
    ]
    with tempfile.TemporaryDirectory(prefix="rhcsumo-options-"):
        try:
            done = subprocess.run(
                command,
                cwd=os.getcwd(),  # where a run resolves the options' relative paths
                capture_output=True,
                text=True,
                errors="replace",
                timeout=CHECK_TIMEOUT_S,
                check=False,
            )
        except subprocess.TimeoutExpired:
            raise ConfigError(
                f"{KEY}: SUMO did not finish one step with them within {CHECK_TIMEOUT_S} s"
            ) from None
        except OSError as exc:
            raise ConfigError(f"{KEY}: cannot start SUMO to check them ({exc})") from None
    if done.returncode == 0:
        return
    lines = [line.strip() for line in (done.stderr + "\n" + done.stdout).splitlines()]
    lines = [line for line in lines if line]
    first = next((i for i, line in enumerate(lines) if line.startswith("Error:")), None)
    said = lines[first] if first is not None else (lines or ["no output"])[0]
    if first is not None and said.endswith(":") and first + 1 < len(lines):
        said += " " + lines[first + 1]  # "On processing option '--x':" then what is wrong
    raise ConfigError(
        f"{KEY} {clip(options, 200)}: SUMO refuses them: {clip(said, 300, quote=False)}"
    )


def check_sumo_options(
    options: list[str], gui: bool, network_file: Path, begin_s: float, step_length_s: float
) -> None:
    """All three checks; the SUMO one only when there are options to check."""
    check_static(options, gui)
    if options:
        check_with_sumo(options, network_file, begin_s, step_length_s)
