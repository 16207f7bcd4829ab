# VDN as the paper's JaxMARL baseline (Appendix Table 1/2 rows shared by both envs).
# Env-specific rows (hidden dim, init scale, buffer, epsilon anneal, num steps -> train_every and chunk_length,
# budget) live in config/envs/.
name: vdn
mac: basic_mac
agent: rnn
learner: q_learner
mixer: vdn
obs_last_action: false
obs_agent_id: true
epsilon_start: 1.0
epsilon_finish: 0.05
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
