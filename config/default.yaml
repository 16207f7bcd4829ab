# Defaults of every config key: this file is the schema. A key that is not here is rejected;
# a value must have the type of the default here (ints are accepted for floats) and lie in its range
# (RANGES in src/utils/config.py, e.g. gamma in [0, 1], lr > 0, counts and intervals >= 1). Merge order: default -> envs/ENV -> algs/ALG -> `with`.

# --- run ---
name: ""                       # run name; "" uses the alg config's name
seed: 0                        # seeds python random, numpy, torch and the envs
t_max: 2050000                 # env transitions to train for
use_cuda: false                # train on the GPU when one is available
torch_threads: 1               # torch.set_num_threads: 1 is fastest for these small nets on a shared 2-core machine (docs/performance.md)
local_results_path: "results"
use_tensorboard: true

# --- env ---
env: mpe_spread                # envs.REGISTRY key
env_args: {}                   # kwargs of the env factory (validated by the env)

# --- runner and training cadence ---
runner: episode
batch_size_run: 8              # envs stepped in lock-step by the runner
train_every: 1024              # env transitions between training phases
updates_per_train: 1           # gradient updates per training phase
overlap_acting: false          # true: collect rollout k+1 with a frozen copy of the agent while the updates due for rollout k run (docs/performance.md)
test_interval: 100000          # env transitions between test phases
test_nepisode: 32              # greedy episodes per test phase
log_interval: 10000            # env transitions between console summaries
console_metrics: compact       # a console summary: compact (return, win rate, loss, epsilon, option switch rate and duration; utils/logging.py COMPACT_STATS) | all (every stat); TensorBoard and sacred get every stat either way
runner_log_interval: 10000     # env transitions between runner stat logs
learner_log_interval: 10000    # env transitions between learner stat logs
log_diagnostics: false         # true: each learner log also logs diag_* stats: every loss term's gradient per parameter group and its share of the step (learners/grad_diagnostics.py), and the learner's own (DIOMIX: option value spread, entropy, greedy switches)

# --- replay ---
buffer_size: 5000              # capacity, in rows (episodes or chunks, see buffer_unit)
batch_size: 32                 # rows (episodes or chunks) per gradient update
buffer_unit: episode           # episode: whole padded episodes (PyMARL) | chunk: chunk_length-slot pieces of each env's stream of episodes (JaxMARL)
chunk_length: 128              # time slots per chunk (buffer_unit: chunk); the paper's "num steps"
buffer_obs_dtype: float32      # replay storage of observations: float32 | float16 | uint8 (needs the env's obs_bound) | units (stores the env's unit snapshot, rebuilds obs and state exactly; SMAX)

# --- agent and controller ---
mac: basic_mac
agent: rnn
rnn_hidden_dim: 64
gru_impl: nn                   # the agent GRU over training sequences (T > 1): nn (nn.GRU; modules/gru.py's step loop where a row has episode starts) | fused (one autograd Function with a hand-written backward, modules/gru_function.py); rollout steps (T = 1) always run torch.gru_cell
agent_init_scale: 1.0          # orthogonal gain of the agent's linear layers
obs_last_action: false         # append the previous action one-hot to observations
obs_agent_id: true             # append the agent id one-hot to observations
action_selector: epsilon_greedy
epsilon_start: 1.0
epsilon_finish: 0.05
epsilon_anneal_time: 80000     # env transitions of the linear decay

# --- learner ---
learner: q_learner
mixer: qmix                    # modules.mixers.REGISTRY key: qmix | vdn
mixing_embed_dim: 64
hypernet_embed: 256
mixer_init_scale: 0.001        # orthogonal gain of the hypernetwork layers
double_q: true
gamma: 0.99
lr: 0.001
optimizer: adamw               # adam | adamw | rmsprop
optim_eps: 0.00001
optim_alpha: 0.99              # RMSprop smoothing constant (PyMARL's optim_alpha)
weight_decay: 0.000001
grad_norm_clip: 10.0
target_update_interval: 200    # gradient updates between hard target syncs

# --- checkpoints and evaluation ---
save_model: true
save_model_interval: 500000    # env transitions between checkpoints
checkpoint_path: ""            # a results/models/<token> directory to load
load_step: 0                   # 0 = the newest checkpoint in checkpoint_path
evaluate: false                # load checkpoint_path, run test_nepisode greedy episodes, exit

# --- DIOMIX --- (options: src/controllers/option_controller.py, losses: src/learners/option_q_learner.py, docs/diomix.md)
n_options: 4                   # options per agent (paper: "agent option dim")
option_epsilon_start: null     # epsilon-greedy over options; null: the same as epsilon_start
option_epsilon_finish: null    # null: the same as epsilon_finish
option_epsilon_anneal_time: null  # null: the same as epsilon_anneal_time
option_mixer: ""               # Psi, the mixer of the option values: "" = `mixer`, with vdn -> vdn_state (VDN + V(s))
option_value_loss: advantage   # advantage: Psi mixes A^i = Q_Omega^i - max Q_Omega^i (eq. 3) | q: Psi mixes Q_Omega^i (fig. 7 ablation)
option_target: stored          # eq. 3's omega_{t+1}: stored (the option the agent ran, SARSA-like) | greedy (argmax of the target's Q_Omega)
kappa: 0.1                     # softmax temperature of the option distributions in L_lambda (eq. 4)
beta_omega: 1.0                # weight of L_Omega in the total loss (eq. 7)
beta_lambda: 0.1               # weight of the KL regulariser L_lambda (eq. 7); 0 = no regulariser (fig. 6 ablation)
option_trunk_grad: false       # config/algs/diomix.yaml sets DIOMIX's: true, all three terms train the GRU trunk | false: L_Omega, L_lambda stop at it (an ablation)
kl_grad_scale: none            # config/algs/diomix.yaml sets DIOMIX's: option_mixer_slope, L_lambda's gradient times Psi's mean |dA_tot/dA^i| (docs/diomix.md "Why the options freeze") | none: as eq. 7
option_trace_episodes: 0       # test episodes per test phase dumped to results/option_traces/<token>/<t_env>.csv; 0 = off

# --- LDSA --- (agent: src/modules/agents/ldsa_agent.py, losses: src/learners/ldsa_learner.py, docs/ldsa.md)
n_subtasks: 4                  # K, subtasks per agent (JAX port agent_num_subtasks; paper's "agent option dim")
subtask_dim: 256               # d, size of the subtask representations phi_k and trajectory embeddings e_i
lambda_phi: 0.001              # weight of the subtask-diversity term D, subtracted from the loss (maximised)
lambda_h: 0.001                # weight of the selection-stability cross-entropy H between consecutive steps

# --- run lifecycle (docs/lifecycle.md) ---
resume: ""                     # a results/models/<token>[/<t_env>] directory: continue that run exactly
keep_checkpoints: 3            # newest checkpoints kept per run (0 keeps all)
save_buffer: true              # checkpoints hold the replay buffer (exact resume); false: networks + counters only
skip_nonfinite_updates: false  # on a NaN/inf loss skip the update instead of stopping the run
q_divergence_bound: 100000.0   # warn when max |Q_tot| of a batch exceeds this
