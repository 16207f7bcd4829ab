# DIOMIX with QMIX mixers (Phi and Psi): qmix.yaml (the paper's Appendix Table 1/2 rows shared by
# both envs) with the option agent, controller and learner. Env-specific rows (hidden dim, init
# scale, buffer, epsilon anneal, num steps -> train_every and chunk_length, budget) live in config/envs/.
# kappa and the betas are not given by the paper: defaults measured in docs/diomix.md.
base: qmix
name: diomix
mac: option_mac
agent: option_rnn
learner: option_q_learner
option_mixer: ""
n_options: 4
option_value_loss: advantage
kappa: 0.1
beta_omega: 1.0
beta_lambda: 0.1
