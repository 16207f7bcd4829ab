# The paper's figure 2 (SMAX maps) at the 2-core workstation budget (docs/reproduce.md "Figure 2"):
#   python src/sweep.py --grid-file=config/sweeps/figure2.yaml with local_results_path=DIR
# Every algorithm gets the same rows: diomix_quick's (small agent and mixer, an update every 64
# env steps, PyMARL's episode replay, a short anneal), which learn within 1e6 steps where the
# paper's Table 1 rows (20e6 steps, an update per 1024) barely start. 1e6 steps per run is the
# largest round budget that lets the 36 runs finish in about 6-7 hours of 2 cores (measured
# throughput: docs/reproduce.md). diomix_quick keeps its beta_lambda 0.001. Epsilon anneals over
# PyMARL's SMAC default of 50k steps, not the quick start's 20k: on 2s3z, runs that turned greedy
# at 20k often had learnt nothing yet and walked into the walls (return 0) for good.
algs: [diomix_quick, ldsa, qmix, vdn]
envs: [smax_2s3z, smax_3s_vs_5z, smax_5m_vs_6m]
seeds: "0-2"
overrides:
  train_every: 64
  rnn_hidden_dim: 64
  epsilon_anneal_time: 50000
  buffer_unit: episode
  mixing_embed_dim: 32
  hypernet_embed: 64
  t_max: 1000000
  test_interval: 50000
  test_nepisode: 32
  log_interval: 50000
  save_model_interval: 100000
  keep_checkpoints: 1
