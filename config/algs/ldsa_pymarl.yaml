# LDSA with the values of the authors' PyMARL code (ldsa.yaml as carried in chaobiubiu/DCC;
# specs/baselines.md 2.4), as far as this pipeline expresses them (docs/ldsa.md, "Configs"):
#  - PyMARL trains once per collected episode and syncs targets every 200 episodes; here one
#    env runs and one update follows every 64 env transitions (about one SMAC/SMAX episode),
#    and targets sync every 200 updates;
#  - the mixer keeps this pipeline's orthogonal hypernetwork init with gain 1e-3 (PyMARL: torch
#    defaults): our SMAX state is not normalised (norm ~60 on 3m), and a gain near 1 starts
#    |Q_tot| in the hundreds to a thousand, so TD errors in the 1e4s swamp the first updates.
# It sets the PyMARL agent size, buffer and epsilon itself, overriding the env config.
base: ldsa
name: ldsa_pymarl
mixing_embed_dim: 32
hypernet_embed: 64
rnn_hidden_dim: 64             # env row: the authors' PyMARL agent size
obs_last_action: true
epsilon_anneal_time: 50000     # env row: the authors' PyMARL anneal
buffer_size: 5000              # env row: the authors' PyMARL buffer
batch_size_run: 1
train_every: 64                # env row: about one update per SMAC episode, as PyMARL
lr: 0.0005
optimizer: rmsprop
optim_alpha: 0.99
optim_eps: 0.00001
weight_decay: 0.0
subtask_dim: 64
buffer_unit: episode
