# Defaults of every config key: this file is the schema. A key that is not here is rejected;
# a value must have the type of the default here (ints are accepted for floats). Merge order: default -> envs/ENV -> algs/ALG -> `with`.

# --- run ---
name: ""                       # run name; "" uses the alg config's name
seed: 0                        # seeds python random, numpy, torch and the envs
t_max: 2050000                 # env transitions to train for
use_cuda: false                # train on the GPU when one is available
torch_threads: 2               # torch.set_num_threads for this process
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
test_interval: 100000          # env transitions between test phases
test_nepisode: 32              # greedy episodes per test phase
log_interval: 10000            # env transitions between console summaries
runner_log_interval: 10000     # env transitions between runner stat logs
learner_log_interval: 10000    # env transitions between learner stat logs

# --- replay ---
buffer_size: 5000              # capacity, in episodes
batch_size: 32                 # episodes per gradient update

# --- agent and controller ---
mac: basic_mac
agent: rnn
rnn_hidden_dim: 64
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
optimizer: adamw               # adam | adamw
optim_eps: 0.00001
weight_decay: 0.000001
grad_norm_clip: 10.0
target_update_interval: 200    # gradient updates between hard target syncs

# --- checkpoints and evaluation ---
save_model: true
save_model_interval: 500000    # env transitions between checkpoints
checkpoint_path: ""            # a results/models/<token> directory to load
load_step: 0                   # 0 = the newest checkpoint in checkpoint_path
evaluate: false                # load checkpoint_path, run test_nepisode greedy episodes, exit
