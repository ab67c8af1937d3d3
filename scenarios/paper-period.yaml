# The paper's t2 figure: a smaller t2 gives less idle distance, until 1 minute (the paper's
# solver could not finish in it). t2 = 1 min plans 1440 times a day; its time budget is t2.
#   python -m rhcsumo replay scenarios/paper-period.yaml
base: paper.yaml
set:
  name: paper-period
  dispatchers:
    - {kind: historical}
    - {kind: rhc}
axes:
  dispatch.period_s: [60, 600, 1800, 3600]
