# DIOMIX quick start for smax_3m on a few CPU cores: diomix.yaml with a small agent, PyMARL's
# mixer sizes (hypernet 64, mixing 32), a short epsilon anneal, 16x more frequent updates and
# PyMARL's replay unit of whole episodes (these override the env rows of config/envs/smax.yaml),
# and a light option regulariser (options switch within an episode).
# Measured in docs/diomix.md.
base: diomix
name: diomix_quick
mixing_embed_dim: 32
hypernet_embed: 64
buffer_unit: episode
beta_lambda: 0.001               # measured on the fixed learner: docs/diomix.md "Quick start"
train_every: 64                # env row: 16x more updates than the paper's cadence, for the quick start
rnn_hidden_dim: 64             # env row: a small agent, for the quick start
epsilon_anneal_time: 20000     # env row: a short anneal, for the quick start
t_max: 500000                  # env row: the quick start's budget
test_interval: 20000           # env row: more test phases in the short budget
test_nepisode: 32              # env row: as the env rows, stated with the budget
log_interval: 20000
