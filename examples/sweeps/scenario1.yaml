# The Makefile's scenario1 experiment (paper Section 4.2, Table 2: five AUVs, no currents) as a
# sweep: all four agents x five seeds, paper-size training. Paths are relative to this file.
#   auvplan sweep examples/sweeps/scenario1.yaml -o results/sweep1      # a local Ray, all cores
#   auvplan report results/sweep1 demo/field.nc -o results/sweep1/report
# writes results/sweep1/table2/runs/<agent>-s<seed>/ (the Makefile's <agent>-s<seed> naming).
field: ../../demo/field.nc          # make demo (or auvplan synth + prep) makes it
scenarios: [../scenarios/table2.yaml]
agents: [gru, lstm, rnn, none]
seeds: [0, 1, 2, 3, 4]
episodes: 5000
config: ../train/paper.yaml
device: auto                        # on Ray: CUDA only when gpus_per_run > 0
cpus_per_run: 1                     # Ray CPUs per run; its torch gets this many threads
gpus_per_run: 0                     # e.g. 0.25: four runs share each GPU
