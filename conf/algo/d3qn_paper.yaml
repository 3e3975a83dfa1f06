# The paper's Table 3, exactly: Adam, batch 64, buffer 10,000, epsilon 0.2, gamma 0.99, lr 1e-4.
# Double DQN (eq. 6) with a delayed target network and Huber loss. The paper does not give the
# target-update rule, the replay ratio or the budget: those below are ours.
defaults:
  - /policy@demonstrations.expert: lattice   # the expert below; policy@algo.demonstrations.expert=NAME
  - _self_
name: d3qn_paper
total_frames: 2000000        # [frames]
frames_per_batch: 512        # [frames] per collection (env.batch_size x steps)
init_random_frames: 5000     # [frames] of random actions before learning
buffer_size: 10000           # [transitions] (Table 3)
batch_size: 64               # (Table 3)
num_updates: 8               # gradient steps per collected batch
gamma: 0.99                  # (Table 3)
n_steps: 1                   # one-step targets, eq. 5-6 (TorchRL's MultiStep when > 1)
lr: 1.0e-4                   # (Table 3) Adam
lr_schedule: constant        # constant | cosine (torch's CosineAnnealingLR over the run's updates)
lr_final: 0.1                # cosine: the last updates' lr, as a fraction of lr
max_grad_norm: 10.0
loss_function: smooth_l1     # Huber
double_dqn: true
prioritized: false
priority_alpha: 0.6
priority_beta: 0.4
exploration:
  eps_init: 0.2              # (Table 3), constant
  eps_end: 0.2
  annealing_frames: 1
target_update:
  kind: hard                 # hard | soft
  interval: 1000             # [updates] hard: copy every N updates
  tau: 0.005                 # soft: Polyak factor per update
demonstrations:              # DQfD (Hester et al. 2018): an expert's transitions, kept all run
  frames: 0                  # [transitions] the expert drives before training; 0: none
  worlds: 64                 # [worlds] it drives at once (training pool episodes)
  batch_size: 64             # demonstrations added to each sampled batch
  margin: 0.8                # large-margin loss: the expert's Q above the others' by this
  weight: 1.0                # that loss's weight beside the TD loss
  pretrain_updates: 0        # gradient steps on demonstrations alone, before collecting
