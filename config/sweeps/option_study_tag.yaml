# The kappa x beta_lambda study of DIOMIX's option settings on mpe_facmac_tag (docs/diomix.md,
# "The option study": its winner rule was written there before it ran):
#   python src/sweep.py --grid-file=config/sweeps/option_study_tag.yaml --cpus-per-run=1 \
#       --archive docs/results/option_study_tag.json with local_results_path=DIR
# Figure 3's rows (the env config's, as config/sweeps/figure3.yaml) at 500k env steps, with the
# routing that all three terms train the trunk and the KL's gradient scaled by Psi's slope, and
# the learner diagnostics.
algs: [diomix]
envs: [mpe_facmac_tag]
seeds: "0-2"
overrides:
  t_max: 500000
  test_interval: 50000
  save_model_interval: 250000
  keep_checkpoints: 1
  option_trunk_grad: true
  kl_grad_scale: option_mixer_slope
  log_diagnostics: true
grid:
  kappa: [0.1, 1.0]
  beta_lambda: [0.01, 0.1, 1.0]
