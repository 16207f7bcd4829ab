# VDN as the paper's JaxMARL baseline: qmix.yaml (the Appendix Table 1/2 rows shared by both envs)
# with the additive mixer. Env-specific rows live in config/envs/.
base: qmix
name: vdn
mixer: vdn
