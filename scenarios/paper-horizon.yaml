# The paper's horizon figure: T = 4 better than T = 2 at most hours, T = 8 the worst.
#   python -m rhcsumo replay scenarios/paper-horizon.yaml
base: paper.yaml
set:
  name: paper-horizon
  dispatchers:
    - {kind: historical}
    - {kind: rhc, name: rhc-T2, horizon_steps: 2}
    - {kind: rhc, name: rhc-T4, horizon_steps: 4}
    - {kind: rhc, name: rhc-T8, horizon_steps: 8}
axes:
  replay.step_s: [60]
