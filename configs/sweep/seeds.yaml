# The recipe before the default (configs/train/small_batch.yaml) over 5 seeds: its result with its
# spread, instead of one run. Two trials at a time on this 2-core machine.
name: seeds
base: small_batch
seeds: 5
max_concurrent: 2
cpus_per_trial: 1
