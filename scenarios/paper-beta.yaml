# The paper's beta table: beta = 0, 2, 10 per degree (s/d error, idle distance, total cost),
# with "without dispatch" (the traces) at beta 10 as the paper does.
#   python -m rhcsumo replay scenarios/paper-beta.yaml
base: paper.yaml
set:
  name: paper-beta
  dispatchers:
    - {kind: historical}
    - {kind: rhc, name: rhc-beta-0, beta_per_deg: 0}
    - {kind: rhc, name: rhc-beta-2, beta_per_deg: 2}
    - {kind: rhc, name: rhc-beta-10, beta_per_deg: 10}
axes:
  replay.step_s: [60]
