# DIOMIX with VDN mixers (Phi = VDN, Psi = VDN + V(s), see docs/diomix.md): paper Appendix Table 1/2 rows shared by both envs.
# Env-specific rows (hidden dim, init scale, buffer, epsilon anneal, num steps -> train_every and chunk_length,
# budget) live in config/envs/.
# kappa and the betas are not given by the paper: defaults measured in docs/diomix.md.
name: diomix_vdn
mac: option_mac
agent: option_rnn
learner: option_q_learner
mixer: vdn
option_mixer: vdn_state
mixing_embed_dim: 64             # hidden width of V(s) in Psi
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
updates_per_train: 1
buffer_unit: chunk              # JaxMARL's replay unit: 32 chunks of chunk_length (num steps) slots per update
batch_size: 32
lr: 0.001
optimizer: adamw
optim_eps: 0.00001
weight_decay: 0.000001
grad_norm_clip: 10.0
target_update_interval: 200
gamma: 0.99
double_q: true
