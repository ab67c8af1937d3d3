#!/usr/bin/env bash
# Regenerates networks/grid/grid.net.xml.gz: a 5x5-junction grid, 200 m blocks, two lanes each
# way, 50 km/h, no traffic lights (priority junctions). Uses netgenerate from the eclipse-sumo
# wheel, so run it inside the project's virtual environment (`make test` creates .venv).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
py="${PYTHON:-$here/../../.venv/bin/python}"
sumo_home="$("$py" -c 'import sumo; print(sumo.SUMO_HOME)')"
SUMO_HOME="$sumo_home" "$sumo_home/bin/netgenerate" \
  --grid --grid.number 5 --grid.length 200 \
  --default.lanenumber 2 --default.speed 13.89 \
  --default-junction-type priority \
  --seed 1 --output-file "$here/grid.net.xml.gz"
