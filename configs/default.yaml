# pavrl: every config key at its default, with its meaning. Generated from
# pavrl/training/config.py by `python -m pavrl.training.config > configs/default.yaml`
# (a test keeps the two equal). Other configs set only what differs from this.
# The world the agents train in.
env:
  # Map name (configs/maps/NAME.txt), map file path, or "generated:WxH:SEED".
  map: paper
  # Train on a distribution of maps instead of env.map: map specs, where "generated:WxH:FIRST-LAST"
  # stands for the generated maps of seeds FIRST..LAST. Every env draws one of them at each reset (a
  # new map every episode); sizes may differ (the engine pads smaller maps with obstacles). env.map
  # stays the map of the greedy evaluations (keep it out of this list to measure generalization).
  # Empty: env.map.
  train_maps: []
  # Envs stepped together by the batched engine. Allowed: [1, 65536].
  num_envs: 16
  # Options of the task (rewards, episode length, radio model...).
  task:
    # Episode length limit (truncation), steps.
    max_steps: 800
    # The mission succeeds, and the episode terminates, when team PEB <= this, metres.
    peb_threshold_m: 1.0
    # Penalty per collision (with an obstacle, the map edge or another agent).
    collision_penalty: 2.0
    # Weight of the SNR progress term (per 10 dB).
    snr_progress_weight: 1.0
    # Weight of the localization-contribution progress term.
    contribution_weight: 0.5
    # Cap on an agent's contribution c_i (a log-ratio of PEBs).
    contribution_clip: 1.0
    # Bonus to every agent at the step the mission succeeds.
    success_bonus: 10.0
    # Cost of every step to every agent (0 in the paper).
    step_penalty: 0.0
    # Cost to an agent of every step it ends without a GPS fix: in a GPS-denied cell, or regaining its
    # fix after leaving one (``gps_reacquire_steps``). 0 in the paper. It gives staying out of GPS-
    # denied areas a stake for the instrumental system too (the revised ``hazard`` regime of issue
    # 47); without it a GPS-denied cell costs only through the localization term, which pays back when
    # the fix returns.
    no_fix_step_cost: 0.0
    # Cue reward on entering a gate.
    gate_cue_value: 5.0
    # Cue reward on entering a GPS-denied area.
    gps_denied_cue_value: -5.0
    # Cue reward on each step out of line of sight.
    nlos_cue_value: -2.0
    # Weight of the cue reward inside the single ``reward`` of the PettingZoo, Gymnasium and torchrl
    # front ends (0: instrumental only, the paper's condition i; 1: both). The engine and every front
    # end's infos report the two apart.
    cue_reward_weight: 0.0
    # Battery capacity in moves (the paper's "internal environment"); 0: no battery (the paper). With
    # a battery each agent observes its level (1 full .. 0 empty, an extra last vector feature), every
    # step drains it, and an empty agent can only hover.
    battery_capacity: 0.0
    # Battery drained by a hovering step, relative to a move.
    battery_hover_drain: 0.5
    # Steps after leaving a GPS-denied cell during which an agent's position error stays that of a
    # GPS-denied cell (its GPS fix is being regained); 0: the error ends on leaving (the paper).
    gps_reacquire_steps: 0
    # Other cells (x, y) the target can stand on (sites 1, 2, ...; site 0 is the map's own target);
    # empty: the target never moves (the paper).
    target_sites: []
    # Tell the agents the current goal: the target site each env plays (0 the map's own target, k
    # ``target_sites[k - 1]``), one-hot, as the last vector features, as a tasking message would send
    # it (Lee et al. 2014's specific-goal blocks). Needs ``target_sites``.
    observe_goal: false
    # Probability that a move slips where slipping is on (set_site): the agent then goes to one of the
    # two cells beside the one it meant, or stays, each a third (hovering never slips). 0: moves are
    # exact (the paper).
    slip_probability: 0.0
    # Side of the egocentric observation patch, cells (odd).
    patch_size: 11
    # Add a fifth patch channel, the cells any agent of the team has stood on this episode: an
    # episodic memory for a policy that has none, so that it can tell cells it has been to from new
    # ones. Costs one byte per cell per env (about 70 MiB for 1024 envs on a 256 x 256 map).
    observe_visits: false
    # Reward to an agent for entering a cell that no agent of its team has stood on this episode (an
    # episodic exploration bonus; 0 in the paper). Needs ``observe_visits``, which makes the bonus a
    # function of what the agent observes.
    new_cell_reward: 0.0
    # SNR is observed divided by this, dB.
    snr_norm_db: 60.0
    # The radio link budget and localization model.
    radio:
      # Target beacon transmit power, dBm.
      tx_power_dbm: -10.0
      # Transmit antenna gain, dBi.
      tx_gain_dbi: 2.0
      # Receive antenna gain, dBi.
      rx_gain_dbi: 2.0
      # Carrier frequency, Hz.
      carrier_hz: 2400000000.0
      # Signal bandwidth, Hz.
      bandwidth_hz: 1000000.0
      # Receiver noise figure, dB.
      noise_figure_db: 10.0
      # Path-loss exponent in line of sight.
      path_loss_exponent_los: 2.0
      # Path-loss exponent without line of sight.
      path_loss_exponent_nlos: 3.5
      # Distances are clamped to at least this, metres (the reference distance).
      min_distance_m: 1.0
      # Range measurements below this SNR are dropped, dB.
      min_snr_db: 0.0
      # Range measurements with a larger standard deviation are dropped, metres.
      max_range_std_m: .inf
      # Own-position error variance per coordinate in GPS-denied cells, m^2.
      gps_denied_position_var_m2: 100.0
      # Own-position error variance per coordinate elsewhere, m^2.
      gps_position_var_m2: 0.0
      # PEB reported when the team's information matrix is singular, metres.
      max_peb_m: 1000.0
  # The nonstationary regime (with env.task.target_sites): the target moves on to the next site every
  # this many training episodes of a run, and the greedy evaluations follow it (0: it stays at the
  # map's own target). Allowed: [0, 1e+09].
  target_switch_episodes: 0
  # With env.task.slip_probability and target_switch_episodes: moves slip only in every other block of
  # target_switch_episodes episodes (blocks 1, 3, ...), so that blocks with and without transition
  # noise alternate (false: they always slip).
  slip_in_alternate_blocks: false
# The learning agent.
agent:
  # "deep": the networks below; "tabular": the paper's tables (agent.tabular; uses agent.dqn.gamma,
  # agent.pavlovian weight / gamma / cues and agent.exploration).
  kind: deep
  # The paper's tabular agent (agent.kind = tabular): tables over each agent's true cell.
  tabular:
    # Learning rate of Q and of the Pavlovian critic at episode 0 (the paper: 0.55). Allowed: [0, 1].
    lr_start: 0.55
    # Its decay per finished episode (the paper: 0.999). Allowed: [0, 1].
    lr_decay: 0.999
    # Its floor (the paper: 0.08). Allowed: [0, 1].
    lr_floor: 0.08
    # Dyna-Q planning updates per real step, env and agent (the paper: 4; 0: Q-learning). Allowed: [0,
    # 1000].
    planning_steps: 4
    # Refuse maps whose tables would need more memory than this, bytes. Allowed: [1, 1.1259e+15].
    max_table_bytes: 1073741824
  # The shared observation encoder and the heads on its latent.
  network:
    # How the encoder reads the patch: "mlp", the patch flattened straight into the MLP; "conv", two
    # 3x3 convolutions (the second of stride 2) before its MLP. Every entry point (train.py, a study
    # shard of any size, Ray) trains the network named here, on any device. "mlp" is the default: on
    # the paper task it learns as well as the convolutions (experiments/encoder/), and under
    # lockstep's vmap its K runs are one batched matmul per layer, where a convolution's per-run
    # weights cost as much as K separate runs on a CPU (BENCHMARKS.md). Configs stored before this
    # choice was explicit said "auto", which trained "conv" (see
    # :func:`pavrl.training.config.stored_config`).
    encoder: mlp
    # Output channels of the two 3x3 convolutions over the patch (the second has stride 2; ``encoder``
    # "conv").
    conv_channels: [8, 16]
    # Width of the encoder's MLP over [patch features, vector] and of every head's hidden layer.
    # Allowed: [1, 65536].
    hidden: 64
    # Size of the latent shared by the instrumental and Pavlovian heads. Allowed: [1, 65536].
    latent: 64
    # One set of parameters for all agents (the agent id is in the observation), or one each.
    share_parameters: true
    # Octaves of Fourier features of the observed position: sin and cos of 2^k * pi * u for k < this,
    # u = x / width and y / height, added to the encoder's input (0: the position as its two numbers
    # only). A network reads cells 1 / side apart as nearly the same input; with k octaves, cells down
    # to about 2^-k of a side apart look different (Tancik et al. 2020). The size of the input does
    # not depend on the map's. At most 16: past 2^16 cells per side a float32 position has no finer
    # digits to encode. Allowed: [0, 16].
    position_octaves: 0
  # Dueling Double DQN on the instrumental reward.
  dqn:
    # Discount of the instrumental return. Allowed: [0, 1].
    gamma: 0.99
    # n-step returns (1: one-step TD). Allowed: [1, 100].
    n_step: 3
    # Adam learning rate. Allowed: [1e-08, 1].
    lr: 0.0005
    # Gradient-norm clip of each update (0: no clipping). Allowed: [0, 1e+09].
    grad_clip: 10.0
    # Huber loss threshold. Allowed: [1e-06, 1e+09].
    huber_delta: 1.0
    # "soft": Polyak averaging after every update with ``tau``; "hard": copy every ``target_period``
    # updates.
    target_update: soft
    # Polyak rate of soft target updates. Allowed: [1e-06, 1].
    tau: 0.005
    # Updates between hard target copies. Allowed: [1, 1e+09].
    target_period: 1000
    # Advantage learning's alpha (Bellemare et al. 2016, "Increasing the action gap"): the target of
    # Q(s, a) loses alpha * (max_b Qbar(s, b) - Qbar(s, a)), which leaves the greedy action's value as
    # it is and widens each other action's gap to it by up to 1 / (1 - alpha), so that an argmax
    # policy is less at the mercy of approximation error where the true gaps are small. 0: Double
    # DQN's own target; 0.9 in the paper's Atari runs. Below 1: alpha = 1 would drop the Bellman
    # backup's contraction (Bellemare et al. 2016). Allowed: [0, 0.99].
    advantage_learning: 0.0
    # Finished training episodes before advantage learning applies (0: from the first update); until
    # then the targets are Double DQN's. Switched on once the softmax has found the target, the
    # widening cannot lock the policy onto an untrained network's arbitrary gaps. Allowed: [0, 1e+09].
    advantage_learning_start: 0
  # The Pavlovian value network V_P and its bias on action selection.
  pavlovian:
    # Weight w_P of the bias B_P(s, a) in the policy; 0 is the instrumental-only condition. Allowed:
    # [0, 1e+06].
    weight: 1.0
    # w_P fades linearly from ``weight`` to 0 over this fraction of the training episodes, a prior
    # that the instrumental system outgrows (0: constant, the paper). The greedy evaluations during
    # training, and a checkpoint's policy, act with the w_P of their episode. Allowed: [0, 1].
    fade_fraction: 0.0
    # "none": B_P as it is (the paper); "q_spread": where an agent's largest |B_P(s, .)| exceeds the
    # spread max_a Q(s, a) - min_a Q(s, a) of its instrumental values, B_P is scaled down to that
    # spread, so that w_P = 1 reorders the actions at most as far as Q separates them.
    bias_limit: none
    # What the bias ranks an agent's successors s' by: "value", V_P(s') (algorithm_notes section 2:
    # B_P = V_P(s') - V_P(s); V_P(s) predicts the cue outcomes after s, not those of arriving in s:
    # pavrl/agents/nstep.py); "cue_and_value", r_P(s') + gamma_P V_P(s'), the cue reward of arriving
    # at s' (its arrival's cue events times the cue values) plus the discounted value of what follows.
    successor_value: value
    # "one": one Pavlovian value V_P of every cue outcome; "two": an appetitive value of the positive
    # cue outcomes (approach) and an aversive one of the negative ones (withdrawal), each learned by
    # its own TD on its part of the cue stream, with its own weight in the bias: B_P = approach_weight
    # B_P+ + withdrawal_weight B_P- (both weights 1: the one-value bias, TD being linear in the cue
    # outcomes), V_P their sum.
    channels: one
    # Weight of the appetitive channel's bias, a factor of w_P (``channels`` "two"). Allowed: [0,
    # 1e+06].
    approach_weight: 1.0
    # Weight of the aversive channel's bias, a factor of w_P (``channels`` "two"). Allowed: [0,
    # 1e+06].
    withdrawal_weight: 1.0
    # "none": w_P as it is (or faded, ``fade_fraction``); "mf_reliability": each agent's w_P times 1 -
    # chi, chi the model-free system's reliability, a Pearce-Hall running estimate from the RPEs of
    # its updates, chi <- chi + gate_rate (1 - min(|RPE|, gate_rpe_max) / gate_rpe_max - chi), from 0:
    # the bias strong while Q is unreliable and again after surprises, weak once Q predicts its
    # returns (uncertainty-gated Pavlovian control, Mahajan et al. 2025). Combines with the fade.
    gate: none
    # Pearce-Hall rate of the gate's reliability (``gate`` "mf_reliability"). Allowed: [1e-08, 1].
    gate_rate: 0.05
    # |RPE| (return units) at which an update counts as fully surprising (``gate``). Allowed: [1e-08,
    # 1e+09].
    gate_rpe_max: 10.0
    # Discount of the Pavlovian value (short: the system is reflexive). Allowed: [0, 1].
    gamma: 0.7
    # Adam learning rate of the Pavlovian head (it shares the optimizer's parameter groups). Allowed:
    # [1e-08, 1].
    lr: 0.0005
    # Stop V_P's gradient at the shared encoder's latent.
    detach_encoder: true
    # Add potential-based shaping gamma * V_P(s') - V_P(s) to the instrumental reward.
    shaping: false
    # Cue values.
    cues:
      # "learned": the paper's learned association, Rescorla-Wagner association of each cue with the
      # instrumental outcome that follows it (algorithm_notes section 3); "innate": unconditioned
      # values, the paper's cue outcomes below, which V_P's TD on the cue stream predicts from the
      # start (configs stored before this name said "fixed").
      mode: learned
      # The innate cue values (entered gate, entered GPS-denied, NLOS step; the paper's) of mode
      # "innate".
      innate_values: [5.0, -5.0, -2.0]
      # Fraction of the training episodes during which cue values are learned (then frozen). Allowed:
      # [0, 1].
      learning_fraction: 0.1
      # Outcome horizon H: an exposure's outcome is the discounted instrumental return of the next H
      # steps. Allowed: [1, 10000].
      horizon: 20
      # Rescorla-Wagner learning rate. Allowed: [1e-08, 1].
      learning_rate: 0.05
      # What an exposure's outcome is compared with: "running_mean", a running mean of the outcomes of
      # all steps (the paper's, algorithm_notes section 3); "state_value", the instrumental value of
      # the state the agent moved from, max_a Q(s, a) of the online network, with the outcome
      # bootstrapped on gamma^H max_a Q of the state H steps later: a cue's value is then the
      # advantage that follows it, which fades as Q learns to expect it.
      baseline: running_mean
      # Rate of the running mean of outcomes over all steps (``baseline`` "running_mean"). Allowed:
      # [1e-08, 1].
      baseline_rate: 0.05
      # Cue value = clip(scale * association, -max_abs, max_abs).
      scale: 1.0
      # Bound on a learned cue value's magnitude. Allowed: [0, 1e+06].
      max_abs: 5.0
  # Exploration: softmax temperature max(floor, start * decay**e) after e episodes, and a count bonus.
  exploration:
    # Temperature at episode 0. Allowed: [1e-06, 1e+06].
    start: 1.0
    # Multiplicative decay per finished episode (the paper: 0.999). Allowed: [1e-06, 1].
    decay: 0.99
    # Lowest temperature (the paper: 0.08). Allowed: [1e-06, 1e+06].
    floor: 0.08
    # Count-based bonus beta (reward per agent-step): each agent's instrumental reward in replay gains
    # beta / sqrt(N), N the visits so far of the cell it arrived in (by the whole team, over the run,
    # per training map), so that unvisited cells look worth visiting (pavrl.agents.novelty). Metrics
    # and cue learning see the env's reward alone. Deep agent only; 0: no bonus. Allowed: [0, 1e+06].
    count_bonus: 0.0
    # Multiplicative decay of count_bonus per finished episode (1: none): beta * decay**e, so that the
    # pull towards unvisited cells fades as the temperature does. Allowed: [1e-06, 1].
    count_bonus_decay: 1.0
  # The learned transition model (an ensemble on the encoder's latent and the action).
  model:
    # Learn the model (from real one-step transitions, alongside the Q updates).
    enabled: false
    # Ensemble members. Allowed: [1, 64].
    members: 5
    # Hidden width of each member's two hidden layers. Allowed: [1, 65536].
    hidden: 128
    # Adam learning rate of the model. Allowed: [1e-08, 1].
    lr: 0.001
  # Dyna-style planning: imagined transitions from the model, mixed into the Q updates.
  dyna:
    # Plan (needs agent.model.enabled, unless model is "oracle").
    enabled: false
    # What imagines: "learned" (the transition-model ensemble) or "oracle" (the env's exact simulator
    # from the stored true state: a perfect model, for measuring what planning can give at best; no
    # warm-up accuracy gate, nothing dropped).
    model: learned
    # Imagined transitions per real one (the paper's 4 planning steps). Allowed: [1, 1000].
    planning_steps: 4
    # Model steps per rollout, branched from replayed real states. Allowed: [1, 100].
    depth: 1
    # Fraction of each Q batch that is imagined (the real part keeps train.batch_size). Allowed: [0,
    # 0.95].
    imagined_fraction: 0.5
    # Extra Q updates per real env step on imagined batches alone (Dyna-Q's planning backups, on top
    # of train.updates_per_step; batches of train.batch_size). Allowed: [0, 100].
    planning_updates: 0.0
    # Capacity of the imagined buffer (kept apart from the real one), team transitions. Allowed: [1,
    # 1e+09].
    buffer_size: 50000
    # Real env steps before planning starts. Allowed: [0, 1e+12].
    warmup_steps: 2000
    # Planning also waits until the model's running move-outcome accuracy reaches this. Allowed: [0,
    # 1].
    min_accuracy: 0.95
    # Drop imagined transitions whose members' move predictions disagree more than this (Jensen-
    # Shannon divergence, nats). Allowed: [0, 10].
    max_disagreement: 0.1
  # How much the model-based values count: Q_hyb = w Q_MB + (1 - w) Q_MF (algorithm_notes 1).
  arbitration:
    # "none": model-free only (w = 0); "lee": w = Lee's P_MB, no learning; "learned": a learned w.
    mode: none
    # Real env steps before the model-based system enters (then P_MB starts at 0.5). Allowed: [0,
    # 1e+12].
    warmup_steps: 2000
    # Model steps of the Q_MB lookahead (1: one model step plus the target network's tail; H > 1
    # follows the target network's greedy actions through the model, MVE-style). Allowed: [1, 20].
    lookahead_steps: 1
    # Pearce-Hall rate of the model-free reliability (per gradient update with ``rpe_source``
    # "replay", per finished episode with "episode"). Allowed: [1e-08, 1].
    pearce_hall_rate: 0.05
    # The model-free reliability's evidence: "replay", the RPEs of each replayed batch; "episode", at
    # each finished episode its discounted return less max_a Q_MF of its first state (a moved goal
    # shows at the first episode that misses it, where replayed batches, nearly all of older episodes,
    # hardly change).
    rpe_source: replay
    # |RPE| at which the model-free system counts as fully surprised. Allowed: [1e-08, 1e+09].
    rpe_max: 10.0
    # The SPE counts the outcome's reward too where this is > 0: SPE = 1 - p(move) (1 - min(|r -
    # r_hat| / spe_reward_scale, 1)), r_hat the model's predicted reward, so a model that has not
    # learned a moved goal's rewards loses reliability as one that mispredicts moves does; 0: the move
    # alone (Lee's FORWARD learner). Allowed: [0, 1e+09].
    spe_reward_scale: 0.0
    # Bin edges of the state prediction errors (small, medium, large).
    spe_bins: [0.3, 0.7]
    # Window of the SPE bin counts, in agent transitions (exponential discounting). Allowed: [1,
    # 1e+12].
    spe_window: 320.0
    # Lee dynamics: amplitude of the MF -> MB rate alpha.
    mf_to_mb_amplitude: 1.0
    # alpha at chi_MF = 1.
    mf_to_mb_at_one: 0.01
    # Lee dynamics: amplitude of the MB -> MF rate beta.
    mb_to_mf_amplitude: 0.5
    # beta at chi_MB = 1.
    mb_to_mf_at_one: 0.1
    # Time step of the dynamics per env step. Allowed: [1e-08, 1].
    dt: 0.1
    # Learned weight w = sigmoid(kappa (chi_MB - chi_MF) + bias): initial kappa.
    kappa_init: 5.0
    # Initial bias.
    bias_init: 0.0
    # Adam learning rate of kappa and bias. Allowed: [0, 1].
    lr: 0.01
    # The return target y of the learned w's loss (the replay's n-step transitions): "model_free", the
    # Double DQN target, bootstrapped on the model-free target network; "hybrid", bootstrapped on
    # max_a of w Q_MB(s', a) + (1 - w) Qbar_MF(s', a) with the one-step Q_MB (algorithm_notes 1.4 B: a
    # target of Q_MF's own pulls w toward the model-free system). "hybrid" costs a one-step lookahead
    # over every next state of each batch.
    target: model_free
    # Weight of KL(Bern(w) || Bern(P_MB)) in the arbitration loss. Allowed: [0, 1e+06].
    kl_weight: 0.1
    # Gradient updates over which that weight falls linearly to 0 (algorithm_notes 1.4 B: "0.1,
    # annealed to 0"), so that the learned w leaves Lee's fixed point once the loss has had time to
    # say where it should go; 0: constant. Allowed: [0, 1e+12].
    kl_anneal_updates: 0
  # The motivational gate: the internal state (the battery, env.task.battery_capacity > 0)
  motivation:
    # Use the gate.
    enabled: false
    # w_P is multiplied by 1 + pavlovian_gain * (1 - battery): more reflexive as energy runs out.
    # Allowed: [0, 1e+06].
    pavlovian_gain: 1.0
    # Learning rates are multiplied by min_learning_scale + (1 - min_learning_scale) * battery (the
    # batch's mean level). Allowed: [0, 1].
    min_learning_scale: 0.2
# Budgets, replay and bookkeeping.
train:
  # Run name: results go to ``<runs_dir>/<name>``.
  name: default
  # Folder of run folders.
  runs_dir: runs
  # Seed of everything (networks, engine, sampling); the run also uses seed + 1 to + 3. Allowed: [0,
  # 2.14748e+09].
  seed: 0
  # Torch device ("cpu", "cuda", "cuda:1", ...).
  device: cpu
  # Finished episodes to train for (over all envs). Allowed: [1, 1e+09].
  episodes: 200
  # Episodes the schedules set by a share of training span: the cue-learning phase
  # (agent.pavlovian.cues.learning_fraction) and w_P's fade (agent.pavlovian.fade_fraction). 0:
  # ``episodes`` as the run starts. A run records the value it started with (its config.yaml and
  # checkpoints), so a resume with a new ``episodes`` continues the same schedules rather than
  # stretching them. Allowed: [0, 1e+09].
  schedule_episodes: 0
  # Stop after this many batched env steps as well (0: no step limit). Allowed: [0, 1e+12].
  max_env_steps: 0
  # Replay capacity, in team transitions (one env step of all agents). Allowed: [1, 1e+09].
  buffer_size: 50000
  # Prioritized replay (alpha 0.6, beta 0.4) instead of uniform.
  prioritized: false
  # Team transitions per gradient update. Allowed: [1, 1e+07].
  batch_size: 64
  # Gradient updates per env step (of all envs). Allowed: [0, 1000].
  updates_per_step: 0.5
  # Env steps collected before the first update. Allowed: [0, 1e+12].
  learning_starts: 500
  # Checkpoint every this many finished episodes (and at the end). Allowed: [1, 1e+09].
  checkpoint_every: 50
  # Keep this many latest checkpoints (the best by evaluation success is kept apart). Allowed: [1,
  # 1000].
  keep_checkpoints: 3
  # Also checkpoint at the first moment these many episodes have finished, kept apart from the
  # rotation as checkpoints/snapshot_<episodes>.pt (e.g. for the Pavlovian value maps).
  snapshot_episodes: []
  # Save the replay buffer in checkpoints (large; resume then continues exactly).
  save_buffer: false
  # Evaluation episodes at each checkpoint (the policy of ``eval_network`` at ``eval_temperature``),
  # for choosing the best (0: none). Allowed: [0, 1e+06].
  eval_episodes: 8
  # Softmax temperature of the evaluation policy (checkpoint evaluations, ``--evaluate``,
  # generalization); 0: the argmax. In a deterministic env an argmax policy repeats any loop of its
  # values forever, where a little randomness steps off it; DQN's own protocol evaluates with epsilon
  # = 0.05 for this reason (Mnih et al. 2015). Allowed: [0, 1e+06].
  eval_temperature: 0.0
  # The network whose policy evaluations measure and ``load_agent`` serves: "online", the network
  # being trained, or "target", its Polyak average (agent.dqn.target_update soft), which moves slower
  # than the online network's policy does between updates; "better": each checkpoint evaluates both
  # and serves the one that scores higher (twice the evaluation episodes; which one acts better
  # differs between maps, RESULTS.md). Deep agent only.
  eval_network: online
  # Print a progress line every this many seconds (0: never). Allowed: [0, 1e+09].
  progress_seconds: 5.0
  # Torch intra-op threads (0: torch's default). Allowed: [0, 1024].
  threads: 0
  # How lockstep training (many runs in one process) evaluates its K runs' observation encoders:
  # "per_run", one run after another inside torch.vmap (on CPU 1.7x faster at K = 64 than "vmap",
  # BENCHMARKS.md); "vmap", torch.vmap's own rule, one grouped convolution for the K runs (few kernel
  # launches, meant for GPUs); "auto": "per_run" for a convolutional encoder on CPU, else "vmap"
  # (agent.network.encoder "mlp" is batched matmuls under vmap). Both compute the same values.
  lockstep_encoder: auto
