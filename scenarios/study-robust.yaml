# Robust against nominal RHC on the paper's disruptive event, the Giants game of 2008-05-31
# (16:00-18:00, sf-north-event.yaml), over three seeds (background traffic and stations).
#   python -m rhcsumo sweep scenarios/study-robust.yaml && python -m rhcsumo report results/study-robust
base: sf-north-event.yaml
set:
  dispatchers:
    - {kind: historical}     # what the traces show: the paper's "without dispatch"
    - {kind: nearest}
    - {kind: rhc}
    - {kind: rhc-robust}
axes:
  simulation.seed: [1, 2, 3]
