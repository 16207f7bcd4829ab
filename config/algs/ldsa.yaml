# LDSA (Yang et al., NeurIPS 2022) as the JAX port the paper compares against: its ldsa_smax.yaml,
# i.e. the paper's Appendix Table 1 rows with 4 subtasks (docs/ldsa.md, specs/baselines.md 2.4).
# Env-specific rows (hidden dim, buffer, epsilon anneal, budget) live in config/envs/: on SMAX
# they give the port's hidden 256, on MPE Table 2's 64. agent_init_scale is ignored by the agent
# (flax default inits, as the port).
base: qmix
name: ldsa
mac: ldsa_mac
agent: ldsa
learner: ldsa_learner
n_subtasks: 4
subtask_dim: 256
lambda_phi: 0.001
lambda_h: 0.001
