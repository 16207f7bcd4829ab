# DIOMIX quick start for smax_3m on a few CPU cores: diomix.yaml with a small agent, PyMARL's
# mixer sizes (hypernet 64, mixing 32), a short epsilon anneal and 16x more frequent updates
# (these override the env rows of config/envs/smax_3m.yaml). Measured in docs/diomix.md:
# >= 90 % test win rate within 500k env steps (9 min on 2 cores).
# kappa and the betas are not given by the paper: defaults measured in docs/diomix.md.
name: diomix_quick
mac: option_mac
agent: option_rnn
learner: option_q_learner
mixer: qmix
option_mixer: ""
mixing_embed_dim: 32
hypernet_embed: 64
mixer_init_scale: 0.001
n_options: 4
option_value_loss: advantage
kappa: 0.1
beta_omega: 1.0
beta_lambda: 0.1
obs_last_action: false
obs_agent_id: true
epsilon_start: 1.0
epsilon_finish: 0.05
option_epsilon_start: -1.0
option_epsilon_finish: -1.0
option_epsilon_anneal_time: -1
batch_size_run: 8
train_every: 64                # env row: 16x more updates than the paper's cadence, for the quick start
updates_per_train: 1
batch_size: 32
lr: 0.001
optimizer: adamw
optim_eps: 0.00001
weight_decay: 0.000001
grad_norm_clip: 10.0
target_update_interval: 200
gamma: 0.99
double_q: true
rnn_hidden_dim: 64             # env row: a small agent, for the quick start
epsilon_anneal_time: 20000     # env row: a short anneal, for the quick start
t_max: 500000                  # env row: the quick start's budget
test_interval: 20000           # env row: more test phases in the short budget
test_nepisode: 32              # env row: as the env rows, stated with the budget
log_interval: 20000
