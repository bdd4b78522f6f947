"""The training loop, once: act, step, store and plan, learn cues, log, learn, checkpoint.

:func:`train_loop` is every run's perception-action-learning loop: one run's
(:class:`~pavrl.training.trainer.Trainer`) and a lockstep shard's K runs
(:class:`~pavrl.training.lockstep.LockstepTrainer`) alike. What differs between them sits
behind two small interfaces:

* the **learner** (:mod:`pavrl.training.learners`): how the agent acts, stores, plans and
  learns (the deep agent, the paper's tables, or K deep runs on a run axis);
* the **run book** (:class:`RunBook`): the runs' counters and schedules (temperature, cue
  phase, the nonstationary regime), where their episode rows go, and when they checkpoint.

A run book's ``episodes`` and ``env_steps`` are numbers for one run and tensors [K] for a
shard; :func:`loop_state` and :func:`restore_loop_state` are the one checkpoint schema of
the loop's state, and its one restore path.
"""

from __future__ import annotations

import abc
from pathlib import Path

import torch
from tensordict import TensorDict

from pavrl.agents.agent import temperature
from pavrl.agents.novelty import VisitCounts
from pavrl.envs.engine import BatchedLocalization
from pavrl.training.checkpoint import PAVLOVIAN_TARGET_VERSION, CheckpointError
from pavrl.training.config import Config, to_dict
from pavrl.training.episodes import accumulate, episode_row, restore_visit_counts, scheduled_regime
from pavrl.training.learners import Learner
from pavrl.training.memory import reuse_freed_memory
from pavrl.training.metrics import MetricsLogger


class RunBook(abc.ABC):
    """The runs a loop trains: their engine, learner, counters, rows and checkpoints.

    Attributes the loop reads and writes: ``config``, ``engine``, ``learner``,
    ``map_identity`` (what ``env.map`` read at the start, :func:`~pavrl.envs.maps.map_identity`),
    ``visits``
    (the count bonus, or None), ``observation`` (the envs' current one), ``episode_sums``
    (per-env sums over the running episodes), ``episodes`` and ``env_steps`` (finished
    episodes and batched env steps: numbers for one run, tensors [K] for K), ``num_runs``
    and ``envs_per_run`` (env ``i`` belongs to run ``i // envs_per_run``)."""

    config: Config
    engine: BatchedLocalization
    learner: Learner
    map_identity: dict
    visits: VisitCounts | None
    observation: TensorDict | None
    episode_sums: dict[str, torch.Tensor]
    episodes: int | torch.Tensor
    env_steps: int | torch.Tensor
    num_runs: int
    envs_per_run: int

    @abc.abstractmethod
    def running(self) -> bool:
        """Whether any run has budget left."""

    def temperature(self) -> float | torch.Tensor:
        """Each run's softmax temperature at its episode count."""
        exploration = self.config.agent.exploration
        return temperature(self.episodes, exploration.start, exploration.decay, exploration.floor)

    def count_step(self) -> None:
        """One batched env step more."""
        self.env_steps += 1

    @abc.abstractmethod
    def visit_bonus(self, nxt: TensorDict) -> torch.Tensor | None:
        """Count the step's arrivals; the count bonus [E, A] (None without it)."""

    @abc.abstractmethod
    def cue_phase(self) -> bool | torch.Tensor:
        """Whether each run is in its cue-learning phase (a bool, or a mask [K])."""

    @abc.abstractmethod
    def logger(self, run: int) -> MetricsLogger | None:
        """Run ``run``'s metrics (None: no run there, an idle slot)."""

    def count_episode(self, run: int) -> int:
        """One more finished episode of run ``run``; its new count."""
        if isinstance(self.episodes, torch.Tensor):
            self.episodes[run] += 1
            return int(self.episodes[run])
        self.episodes += 1
        return self.episodes

    def run_env_steps(self, run: int) -> int:
        """Batched env steps of run ``run``."""
        return int(self.env_steps[run]) if isinstance(self.env_steps, torch.Tensor) else self.env_steps

    def schedule_regime(self) -> None:
        """Where each run's next episodes play: env.target_switch_episodes' schedule."""
        if self.config.env.target_switch_episodes:
            site, slipping = scheduled_regime(self.config, self.episodes)
            if isinstance(site, torch.Tensor):
                site = site.repeat_interleave(self.envs_per_run)
                slipping = slipping.repeat_interleave(self.envs_per_run)
            self.engine.set_site(site, slipping)

    @abc.abstractmethod
    def tick(self, tau: float | torch.Tensor, ended: set[int]) -> None:
        """After each step (``ended``: the runs an episode of which just ended): checkpoint
        and evaluate when due, print progress, and for a shard hand finished runs' slots on."""


def train_loop(book: RunBook) -> None:
    """Train ``book``'s runs until none has budget left (one batched step of every env per
    pass), reading top to bottom."""
    learner, engine = book.learner, book.engine
    reuse_freed_memory()  # a step's large tensors from freed memory, not fresh pages
    while book.running():
        # 1. Act: softmax over Q (Q_hyb with arbitration) plus the Pavlovian bias (w_P fading
        # where it does), at each run's temperature.
        tau = book.temperature()
        actions, acting_state = learner.act(book.observation, tau, book.episodes)
        # 2. Step every env; finished envs restart on their own.
        out = engine.step(actions)
        nxt = out["next"]
        book.count_step()
        # 3. Store and learn from the real step (the count bonus in its reward when on):
        # replay, Dyna's imagined transitions and the arbitration's SPE, or the tables.
        bonus = book.visit_bonus(nxt)
        sums = learner.observe(
            book.observation, actions, nxt, acting_state, bonus, tau, book.env_steps, book.episodes
        )
        # 4. Associate cues with what follows them, in each run's cue phase.
        learner.learn_cues(book.observation, nxt, book.cue_phase())
        # 5. Bookkeeping of finished episodes; where the next episodes play.
        accumulate(book.episode_sums, nxt, bonus)
        for key, value in sums.items():
            book.episode_sums[key] += value
        ended = log_finished_episodes(book, nxt, tau)
        book.schedule_regime()
        book.observation = out["observation"]
        # 6. Gradient updates (and Dyna-Q planning backups) due after this step.
        learner.update(book.env_steps, book.episodes)
        # 7. Checkpoints and evaluations when due; progress.
        book.tick(tau, ended)


def log_finished_episodes(book: RunBook, nxt: TensorDict, tau: float | torch.Tensor) -> set[int]:
    """Write the metrics.csv row of every episode that step outcome ``nxt`` ended, count it,
    and zero its env's sums; return the runs whose episodes ended."""
    done = nxt["done"]
    if not bool(done.any()):
        return set()
    learner, per_run = book.learner, book.envs_per_run
    cue_values = learner.cues.values().reshape(book.num_runs, -1).tolist()
    taus = tau.tolist() if isinstance(tau, torch.Tensor) else [tau]
    columns = learner.episode_columns()
    ended = set()
    for env in done.nonzero().squeeze(-1).tolist():
        run = env // per_run
        logger = book.logger(run)
        if logger is None:
            continue
        sums = {key: float(value[env]) for key, value in book.episode_sums.items()}
        episode = book.count_episode(run)
        row = episode_row(
            episode, book.run_env_steps(run) * per_run, nxt, env, sums, taus[run], cue_values[run]
        )
        row.update(columns[run])
        row["spe"] = sums["spe"] / row["episode_steps"] if learner.has_model else ""
        logger.log_episode(row)
        ended.add(run)
    for value in book.episode_sums.values():
        value[done] = 0.0
    learner.reset_losses(ended)
    return ended


def loop_state(book: RunBook, save_buffer: bool) -> dict:
    """The loop's state of ``book`` as a checkpoint payload: ``config``, ``observation_shapes``,
    ``agent``, ``cues``, ``counters`` (episodes, env_steps and the learner's), ``engine``,
    ``visits``, ``collector`` (observation, episode sums, n-step window, loss sums) and the
    learner's other parts (planner, streams, with ``save_buffer`` the replay)."""
    learned = book.learner.state_dict(save_buffer)
    return {
        "config": to_dict(book.config),
        "map": book.map_identity,
        "observation_shapes": book.engine.observation_shapes,
        "agent": learned.pop("agent"),
        "cues": book.learner.cues.state_dict(),
        "counters": {"episodes": book.episodes, "env_steps": book.env_steps, **learned.pop("counters")},
        "engine": book.engine.state_dict(),
        "visits": book.visits.state_dict() if book.visits is not None else None,
        "collector": {
            "observation": book.observation.to_dict(),
            "episode": dict(book.episode_sums),
            "window": learned.pop("window"),
            "losses": learned.pop("losses"),
        },
        **learned,
    }


#: The learner's parts of a checkpoint besides agent, counters, window and losses.
_LEARNER_PARTS = ("planner", "replay_rng", "streams", "replay", "imagined_replay", "episode_surprise")


def check_same_map(state: dict, now: dict, source: str | Path) -> None:
    """Refuse to continue checkpoint ``state`` on a map other than the one it trained on:
    ``env.map`` now reads ``now`` (:func:`~pavrl.envs.maps.map_identity`), and a map is known
    by its contents, not its name or path (checkpoints from before this record none)."""
    trained = state.get("map")
    if trained is None or trained["digest"] == now["digest"]:
        return

    def where(identity: dict) -> str:
        path = f", {identity['path']}" if identity["path"] else ""
        return f"{identity['spec']!r}{path}, contents {identity['digest'][:12]}"

    raise CheckpointError(
        f"{source}: the run trained on map {where(trained)}; env.map now reads {where(now)}, "
        "another map: continue the run on the map it trained on"
    )


def check_pavlovian_target(state: dict, config: Config, source: str | Path) -> None:
    """Refuse to continue a deep run whose checkpoint (``state``) predates V_P's present
    target (:data:`~pavrl.training.checkpoint.PAVLOVIAN_TARGET_VERSION`) where V_P reaches
    its behaviour (a bias, shaping, or V_P's gradient in the shared encoder): its V_P learned
    another quantity than the one it would continue to learn."""
    pav = config.agent.pavlovian
    acts = pav.weight > 0 or pav.shaping or not pav.detach_encoder
    version = state.get("version", PAVLOVIAN_TARGET_VERSION)
    if config.agent.kind == "deep" and acts and version < PAVLOVIAN_TARGET_VERSION:
        raise CheckpointError(
            f"{source}: cannot resume: checkpoint version {version} trained V_P on the cue of "
            f"arriving in each state as well; since version {PAVLOVIAN_TARGET_VERSION} V_P "
            "predicts the cue outcomes after it, and this run's policy reads V_P: its networks "
            "still evaluate (--evaluate), but the run cannot continue: train it anew"
        )


def restore_loop_state(book: RunBook, state: dict, source: str | Path) -> None:
    """Restore :func:`loop_state`'s checkpoint ``state`` (read from ``source``) into ``book``,
    whose config already matches; refuse (CheckpointError) a map whose contents changed."""
    check_same_map(state, book.map_identity, source)
    check_pavlovian_target(state, book.config, source)
    collector = state["collector"]
    learned = {key: state[key] for key in ("agent", "counters", *_LEARNER_PARTS) if key in state}
    learned.update(window=collector["window"], losses=collector["losses"])
    book.learner.load_state_dict(learned)
    book.learner.cues.load_state_dict(state["cues"])
    counters = state["counters"]
    if isinstance(book.episodes, torch.Tensor):
        book.episodes.copy_(counters["episodes"])
        book.env_steps.copy_(counters["env_steps"])
    else:
        book.episodes, book.env_steps = int(counters["episodes"]), int(counters["env_steps"])
    book.engine.load_state_dict(state["engine"])
    restore_visit_counts(book.visits, state, source)
    book.observation = TensorDict(collector["observation"], batch_size=[book.engine.num_envs]).to(
        book.engine.device
    )
    # Checkpoints of earlier versions lack some sums; they start at zero.
    book.episode_sums.update({k: v.to(book.engine.device) for k, v in collector["episode"].items()})
