# Idle distance by hour for the prediction horizon T = 2, 4, 8 steps of t2 = 10 min (the paper's
# Fig. "compare_T"). Two weekdays, 17:00-19:00.
#   python -m rhcsumo sweep scenarios/study-horizon.yaml && python -m rhcsumo report results/study-horizon
base: sf-north-study.yaml
set:
  simulation.end_s: 68400   # 19:00
  dispatchers:
    - {kind: nearest}
    - {kind: rhc, name: rhc-T2, horizon_steps: 2}
    - {kind: rhc, name: rhc-T4, horizon_steps: 4}
    - {kind: rhc, name: rhc-T8, horizon_steps: 8}
axes:
  demand.date: [2008-05-20, 2008-05-21]
