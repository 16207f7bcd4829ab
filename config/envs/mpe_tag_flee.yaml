# MPE simple_tag_v3 (PettingZoo mpe2), 3 learning predators vs 1 scripted prey that flees the nearest predator
# (not the paper's Tag, which is mpe_facmac_tag); hyperparameters: paper Table 2
env: mpe_tag_flee
env_args:
  n_agents: 3
  n_obstacles: 2
  max_cycles: 25
t_max: 2050000
buffer_size: 5000
train_every: 200
chunk_length: 25
rnn_hidden_dim: 64
agent_init_scale: 2.0
epsilon_anneal_time: 80000
test_interval: 100000
test_nepisode: 32
