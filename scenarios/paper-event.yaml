# The paper's event day: the Giants game at AT&T Park on Saturday 2008-05-31; the robust RHC
# (the bootstrap interval of demand) against the nominal one and no dispatch.
#   python -m rhcsumo replay scenarios/paper-event.yaml
base: paper.yaml
set:
  name: paper-event
  replay.dates: [2008-05-31]
  dispatchers:
    - {kind: historical}
    - {kind: rhc}
    - {kind: rhc-robust}
axes:
  replay.step_s: [60]
