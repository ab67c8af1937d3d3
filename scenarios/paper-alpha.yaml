# The paper's alpha figure: the s/d error falls as alpha (degrees a taxi may be sent per step)
# grows. beta 0 isolates alpha's effect.
#   python -m rhcsumo replay scenarios/paper-alpha.yaml
base: paper.yaml
set:
  name: paper-alpha
  dispatchers:
    - {kind: historical}
    - {kind: rhc, name: rhc-alpha-0.01, alpha_deg: 0.01, beta_per_deg: 0}
    - {kind: rhc, name: rhc-alpha-0.02, alpha_deg: 0.02, beta_per_deg: 0}
    - {kind: rhc, name: rhc-alpha-0.05, alpha_deg: 0.05, beta_per_deg: 0}
    - {kind: rhc, name: rhc-alpha-0.1, alpha_deg: 0.1, beta_per_deg: 0}
axes:
  replay.step_s: [60]
