# The kappa x beta_lambda study of DIOMIX's option settings on smax_2s3z (docs/diomix.md, "The
# option study": its winner rule was written there before it ran):
#   python src/sweep.py --grid-file=config/sweeps/option_study_2s3z.yaml --cpus-per-run=1 \
#       --archive docs/results/option_study_2s3z.json with local_results_path=DIR
# Figure 2's rows (config/sweeps/figure2.yaml) at 500k env steps, with the routing that all three
# terms train the trunk and the KL's gradient scaled by Psi's slope, and the learner diagnostics.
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
  option_trunk_grad: true
  kl_grad_scale: option_mixer_slope
  log_diagnostics: true
grid:
  kappa: [0.1, 1.0]
  beta_lambda: [0.01, 0.1, 1.0]
