# DIOMIX with QMIX mixers (Phi and Psi): qmix.yaml (the paper's Appendix Table 1/2 rows shared by
# both envs) with the option agent, controller and learner. Env-specific rows (hidden dim, init
# scale, buffer, epsilon anneal, num steps -> train_every and chunk_length, budget) live in config/envs/.
# kappa and the betas are not given by the paper: kappa and beta_lambda are the option study's
# winner (docs/diomix.md, "The option study": its rule, written before it ran, applied as written).
base: qmix
name: diomix
mac: option_mac
agent: option_rnn
learner: option_q_learner
option_mixer: ""
n_options: 4
option_value_loss: advantage
kappa: 1.0
beta_omega: 1.0
beta_lambda: 0.01
# Fig. 1c and Algorithm 1: every term trains the trunk. The KL's gradient reaches the agent at
# the scale of the mixed option loss (a departure, measured: docs/diomix.md "Why the options
# freeze"). Set here, not in default.yaml, so that the records of the runs that never read these
# keys (QMIX, VDN, LDSA) keep matching their sweeps' specs.
option_trunk_grad: true
kl_grad_scale: option_mixer_slope
