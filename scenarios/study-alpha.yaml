# Mismatch against alpha, the farthest a vacant taxi may be sent in one step (the paper's
# Fig. "compare_alphak"). Two weekdays, 17:00-18:00, beta_per_km at its default (0.005).
#   python -m rhcsumo sweep scenarios/study-alpha.yaml && python -m rhcsumo report results/study-alpha
base: sf-north-study.yaml
set:
  dispatchers:
    - {kind: nearest}
    - {kind: rhc, name: rhc-alpha-500, alpha_m: 500}
    - {kind: rhc, name: rhc-alpha-1000, alpha_m: 1000}
    - {kind: rhc, name: rhc-alpha-2000, alpha_m: 2000}
    - {kind: rhc, name: rhc-alpha-4000, alpha_m: 4000}
    - {kind: rhc, name: rhc-alpha-8000, alpha_m: 8000}
axes:
  demand.date: [2008-05-20, 2008-05-21]
