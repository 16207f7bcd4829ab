# The paper's figure 3 (MPE) at the paper's full budget, 2.05e6 env steps, with every algorithm's
# paper config and the env rows of config/envs/ (Table 2) (docs/reproduce.md "Figure 3"):
#   python src/sweep.py --grid-file=config/sweeps/figure3.yaml with local_results_path=DIR
algs: [diomix, ldsa, qmix, vdn]
envs: [mpe_spread, mpe_facmac_tag]
seeds: "0-2"
overrides:
  save_model_interval: 200000
  keep_checkpoints: 1
