# SMAX (numpy port of JaxMARL's HeuristicEnemySMAX), 3m; hyperparameters: paper Table 1.
# The family of every map: --env-config=smax_<map> is this file with env_args.map_name=<map>
# (smax_25m, smax_27m_vs_30m and smax_smacv2_20_units add their replay storage).
variants: env_args.map_name
env: smax
env_args:
  map_name: "3m"
  reward_scale: 10.0
  max_steps: 100
  walls_cause_death: true
  see_enemy_actions: true
  attack_mode: "closest"
t_max: 20000000
buffer_size: 3000
train_every: 1024
chunk_length: 128
rnn_hidden_dim: 256
agent_init_scale: 1.0
epsilon_anneal_time: 800000
test_interval: 100000
test_nepisode: 32
