# LDSA (Yang et al., NeurIPS 2022) as the JAX port the paper compares against: its ldsa_smax.yaml,
# i.e. the paper's Appendix Table 1 rows with 4 subtasks (docs/ldsa.md, specs/baselines.md 2.4).
# Env-specific rows (hidden dim, buffer, epsilon anneal, budget) live in config/envs/: on SMAX
# they give the port's hidden 256, on MPE Table 2's 64. agent_init_scale is ignored by the agent
# (flax default inits, as the port).
name: ldsa
mac: ldsa_mac
agent: ldsa
learner: ldsa_learner
mixer: qmix
mixing_embed_dim: 64
hypernet_embed: 256
mixer_init_scale: 0.001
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
n_subtasks: 4
subtask_dim: 256
lambda_phi: 0.001
lambda_h: 0.001
