# The paper's figures 6 (the KL regulariser on and off) and 7 (options learned through A_tot, eq. 3,
# or through Q_tot, the classic IGM) on smax_2s3z, with the option traces of figures 4 and 5
# (docs/reproduce.md, "Figures 4-7"):
#   python src/sweep.py --grid-file=config/sweeps/figure6_7_2s3z.yaml --cpus-per-run=1 \
#       --archive docs/results/figures4_7.json with local_results_path=DIR
# Figure 2's rows (config/sweeps/figure2.yaml) at the option study's 500k env steps and DIOMIX's
# defaults otherwise (kappa 1.0: the study's winner); the first greedy test episode of every test
# phase is traced. Figure 6 reads the option_value_loss=advantage cells (beta_lambda 0.01, the
# default, against 0), figure 7 the beta_lambda=0.01 cells (advantage against q); the fourth cell
# (beta_lambda 0 with q) completes the grid.
algs: [diomix_quick]
envs: [smax_2s3z]
seeds: "0-2"
overrides:
  train_every: 512
  rnn_hidden_dim: 64
  epsilon_anneal_time: 200000
  buffer_unit: episode
  mixing_embed_dim: 32
  hypernet_embed: 64
  t_max: 500000
  test_interval: 50000
  test_nepisode: 32
  log_interval: 50000
  save_model_interval: 250000
  keep_checkpoints: 1
  option_trace_episodes: 1
grid:
  beta_lambda: [0.01, 0.0]
  option_value_loss: [advantage, q]
