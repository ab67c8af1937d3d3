# The paper's regions figure: idle distance falls with more regions, then stays flat.
#   python -m rhcsumo replay scenarios/paper-regions.yaml
base: paper.yaml
set:
  name: paper-regions
  dispatchers:
    - {kind: historical}
    - {kind: rhc}
axes:
  regions.grid: [[2, 2], [3, 3], [4, 4], [5, 5], [6, 6]]
