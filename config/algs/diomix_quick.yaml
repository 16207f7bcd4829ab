# DIOMIX quick start for smax_3m on a few CPU cores: diomix.yaml with a small agent, PyMARL's
# mixer sizes (hypernet 64, mixing 32), a short epsilon anneal, 16x more frequent updates and
# PyMARL's replay unit of whole episodes (these override the env rows of config/envs/smax.yaml),
# and diomix.yaml's option settings (the option study's winner; checked on untuned seeds in
# docs/diomix.md, "Quick start on untuned seeds").
# Measured in docs/diomix.md.
base: diomix
name: diomix_quick
mixing_embed_dim: 32
hypernet_embed: 64
buffer_unit: episode
train_every: 64                # env row: 16x more updates than the paper's cadence, for the quick start
rnn_hidden_dim: 64             # env row: a small agent, for the quick start
epsilon_anneal_time: 20000     # env row: a short anneal, for the quick start
t_max: 500000                  # env row: the quick start's budget
test_interval: 20000           # env row: more test phases in the short budget
test_nepisode: 32              # env row: as the env rows, stated with the budget
log_interval: 20000
