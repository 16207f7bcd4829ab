# The paper's figure 2 (SMAX maps) at the 2-core workstation budget (docs/reproduce.md "Figure 2"):
#   python src/sweep.py --grid-file=config/sweeps/figure2.yaml --archive docs/results/figure2.json \
#       with local_results_path=DIR
# Every algorithm gets the same rows: diomix_quick's small agent and mixer and PyMARL's episode
# replay (batches of 32 whole episodes), an update every 512 env steps (about 8 new episodes per
# 32 sampled: the replay ratio of the paper's Table 1 rows, 32 chunks of 128 per 1024 steps) and
# a short anneal. The learner is almost all of a run's time (an update on 32 x ~60-slot episodes
# costs 0.1-0.9 s here, LDSA the most), so the update cadence sets the budget: at the quick
# start's update every 64 steps the 36 runs took about 17 hours of this machine; at 512 the whole
# grid at 1e6 env steps took 2.6 hours, so 2e6 steps fit the 6 hours (about 5.2; docs/reproduce.md,
# "The budget, measured"). A run finished at 1e6 continues from its last checkpoint, as the token
# leaves t_max out. diomix_quick has diomix.yaml's option settings. Epsilon anneals over 200k steps,
# about 390 updates: PyMARL's 50k at an update per episode and JaxMARL's 10 % of 1e7 steps both
# leave 800-1000 updates before the policy turns greedy, 50k here would leave 100, and on 2s3z
# runs greedy on a barely trained net walk into the walls (SMAX kills a unit there) and may
# never recover (docs/reproduce.md).
algs: [diomix_quick, ldsa, qmix, vdn]
envs: [smax_2s3z, smax_3s_vs_5z, smax_5m_vs_6m]
seeds: "0-2"
overrides:
  train_every: 512
  rnn_hidden_dim: 64
  epsilon_anneal_time: 200000
  buffer_unit: episode
  mixing_embed_dim: 32
  hypernet_embed: 64
  t_max: 2000000
  test_interval: 50000
  test_nepisode: 32
  log_interval: 50000
  save_model_interval: 100000
  keep_checkpoints: 1
