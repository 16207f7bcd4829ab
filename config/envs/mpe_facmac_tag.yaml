# The paper's Tag: FACMAC predator-prey (Peng et al. 2021) as JaxMARL's SimpleFacmacMPE3a ships it, on mpe2's
# simple_tag world with discrete actions: 3 learning predators, 1 scripted prey, 2 landmarks, view radius 1.5.
# variant: jaxmarl (JaxMARL 0.2.0's prey and masks) | facmac (oxwhirl/facmac's); see docs/envs.md.
# Hyperparameters: paper Table 2
env: mpe_facmac_tag
env_args:
  variant: jaxmarl
  view_radius: 1.5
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
