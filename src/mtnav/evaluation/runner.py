"""The eval runner: a split's episode lists, run by an agent in a batched env, scored and aggregated.

Episodes come from the dataset's ``test_val_split`` lists, the first N of each room type (the field runs 250),
in file order. Entries that cannot be run faithfully are skipped *and counted* in the results (``skipped`` by
reason, with examples), never run with another meaning: a scene the dataset does not have, a goal class no state
of the scene can see, a start farther than the snap limit from every state. Starts made with an older simulator
are snapped to the nearest state by the offline layer (``snapped`` counts them). Rewards are the base reward R_B
only (the R_MA schedule is for training).

Episode wall time is the batch's step time (env and agent) shared equally by the episodes running in it.

With ``record=True`` each episode's dict also gets ``"steps"`` (see :class:`StepRecorder`): what the agent did
at every step and, for agents that expose ``activations`` (the MT policy), each thinking's mean ``XT_c`` — what
``mtnav viz`` draws (the paper's Figure 6) and summarises by phase.
"""

from __future__ import annotations

import logging
import time
from collections import Counter
from pathlib import Path
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from mtnav.constants import TARGET_CLASSES
from mtnav.contracts import CONFIDENCE_COLUMN
from mtnav.env.aggregate import aggregate
from mtnav.config.task import LEGACY_OBSTACLE_REPEATS, MemoryConfig, RewardConfig, TaskConfig, with_items
from mtnav.env.episodes import EpisodeSpec, spec_from_episode
from mtnav.env.scenes import SceneProvider
from mtnav.env.transition import transition
from mtnav.env.vector import VectorObjectNavEnv
from mtnav.errors import MissingFileError, OptionError
from mtnav.evaluation.agent_factory import make_agent
from mtnav.evaluation.agents import AgentContext
from mtnav.evaluation.results import RESULTS_FORMAT, RESULTS_VERSION, write_results
from mtnav.offline.episodes import EPISODE_SPLITS, Episode
from mtnav.offline.errors import DatasetError
from mtnav.offline.reader import OfflineDataset, episode_files_at
from mtnav.offline.verify import check_task_data, episode_key, read_episode_list

DEFAULT_NUM_ENVS = 32

log = logging.getLogger(__name__)


def load_eval_episodes(dataset: OfflineDataset, scenes: SceneProvider, split: str,
                       per_room: int | None = None, lists: str | Path | None = None
                       ) -> tuple[list[EpisodeSpec], dict[str, Any]]:
    """Runnable episodes of a split and the account of what was skipped, snapped or re-goaled.

    ``lists``: a folder of the field's released lists (``{room}_{split}_22.pkl``, in it or in its
    ``test_val_split/``) to run instead of the dataset's own. They were drawn in an older simulator, so their goals
    are resolved to this dataset's instances of the goal type and their starts snapped (``regoaled``, ``snapped``),
    and what cannot run here is skipped and counted. The dataset's own lists are held to its objects: an unknown
    objectId in them is damage, refused.
    """
    if split not in EPISODE_SPLITS:
        raise OptionError(f"--split must be one of {', '.join(EPISODE_SPLITS)}, got {split!r}")
    if per_room is not None and per_room < 1:
        raise OptionError(f"--episodes must be >= 1, got {per_room}")
    if lists is not None:
        if not Path(lists).is_dir():
            raise MissingFileError(f"--lists {lists}: no such folder")
        files = episode_files_at(lists, split)
        if not files:
            raise MissingFileError(f"--lists {lists}: no {split} episode lists ({{room}}_{split}_22.pkl or .json)")
    else:
        files = dataset.episode_files(split)
    if not files:
        raise MissingFileError(f"{dataset.root}: no {split} episode lists in test_val_split/")
    skipped: Counter = Counter()
    examples: list[str] = []
    snapped = regoaled = listed = 0
    specs: list[EpisodeSpec] = []
    short: list[str] = []
    for room, path in files.items():
        entries = read_episode_list(path) or []
        if per_room is not None and per_room > len(entries):
            short.append(f"{path.name} holds {len(entries)}")
        entries = entries[:per_room]
        listed += len(entries)
        known = [(i, e) for i, e in enumerate(entries) if e.scene in scenes]
        if dataset.ours and lists is None:
            _check_task_data(path, known, scenes)
        for i, e in enumerate(entries):
            if e.scene not in scenes:
                skipped["unknown_scene"] += 1
                if len(examples) < 10:
                    examples.append(f"{path.name}[{i}]: scene {e.scene} is not in the dataset")
        res = dataset.resolve([e for _, e in known], warn=False)
        dropped = {j for j, _ in res.skipped}
        for j, reason in res.skipped:
            skipped["start_beyond_snap_limit" if j in res.too_far else "goal_visible_from_nowhere"] += 1
            if len(examples) < 10:
                examples.append(f"{path.name}[{known[j][0]}]: {reason}")
        kept = [known[j][0] for j in range(len(known)) if j not in dropped]
        snapped += res.snapped
        regoaled += res.regoaled
        for i, e in zip(kept, res.episodes):
            specs.append(spec_from_episode(e, scenes, f"{room}/{i}"))
    if short:
        log.warning("%s episodes asked per list, but %s: each such list is run whole", per_room, ", ".join(short))
    account = {"listed": listed, "skipped": dict(skipped), "skip_examples": examples, "snapped": snapped,
               "regoaled": regoaled, "lists": None if lists is None else str(lists)}
    if lists is not None:
        log.warning("%s: %d %s episodes listed; %d goals resolved to this dataset's instances of their type, %d "
                    "starts snapped, %d unrunnable here", lists, listed, split, regoaled, snapped,
                    sum(skipped.values()))
    if skipped:
        log.warning("%d of %d %s episodes skipped (%s); the results count them", sum(skipped.values()), listed,
                    split, ", ".join(f"{k}: {v}" for k, v in skipped.items()))
    if not specs:
        raise DatasetError(dataset.root, "", f"none of the {listed} {split} episodes can be run here "
                                             f"({examples[0] if examples else 'empty lists'})")
    return specs, account


def _check_task_data(path: Path, known: list[tuple[int, Episode]], scenes: SceneProvider) -> None:
    """The lists of a dataset built here name the objects of its scenes; an episode whose ``task_data`` does not
    is refused as ``mtnav data check`` reports it (the list is damaged), not quietly re-goaled by type."""
    for i, e in known:
        ids = getattr(scenes[e.scene].data, "object_ids", None)
        if ids is not None:
            check_task_data(path, episode_key(i, e), e, ids, True, None)


class StepRecorder:
    """Per-step data of each running episode, attached to its metric dict as ``"steps"`` when it ends.

    ``steps`` holds ``keys`` (L + 1 state keys: the start, then the state after each action, as
    ``EpisodeRecord.states``), ``actions``, ``collided`` (L each), ``detected`` (L lists: the classes whose best
    detection the agent was given before acting, confidence > 0), ``target_conf`` (L: the target's confidence
    then) and, when the agent exposes ``activations``, ``activations[thinking]`` (L floats: the activation that
    chose action t, computed from the observation at state t). The final state of an episode is derived from its
    last move (the env autoresets in the same step), and checked against the episode's length.
    """

    def __init__(self, env: VectorObjectNavEnv) -> None:
        self.env = env
        self._rows: list[dict | None] = [None] * env.num_envs

    def _key(self, state: int) -> str:
        bank = self.env.bank
        k = int(bank.scene_of[state])
        return bank.scenes[k].data.keys[state - int(bank.offsets[k])]

    def start(self, mask: np.ndarray) -> None:
        """Open buffers for the rows that have just begun an episode."""
        for i in np.flatnonzero(mask & self.env.active).tolist():
            self._rows[i] = {"episode_id": self.env.current_episodes[i].episode_id,
                             "keys": [self._key(int(self.env.state[i]))], "actions": [], "collided": [],
                             "detected": [], "target_conf": [], "activations": {}}

    def before_step(self, obs: dict[str, np.ndarray], actions: np.ndarray, agent: Any) -> np.ndarray:
        """Note each active row's action, what it was shown, and the agent's activations; returns the states."""
        acts = getattr(agent, "activations", None) or {}
        objects = obs["objects"]
        for i in np.flatnonzero(self.env.active).tolist():
            r = self._rows[i]
            conf = objects[i, :, CONFIDENCE_COLUMN]
            r["actions"].append(int(actions[i]))
            r["detected"].append([TARGET_CLASSES[c] for c in np.flatnonzero(conf > 0).tolist()])
            r["target_conf"].append(float(conf[int(self.env.target[i])]))
            for name, values in acts.items():
                r["activations"].setdefault(name, []).append(float(np.asarray(values)[i]))
        return self.env.state.copy()

    def after_step(self, before: np.ndarray, active: np.ndarray, info: dict[str, Any]) -> None:
        """Append each stepped row's new state; a row whose episode ended in this step gets the state its last action
        led to, replayed through the transition rule (the target only decides success, not the state)."""
        ended = info.get("_episode_records")
        bank = self.env.bank
        for i in np.flatnonzero(active).tolist():
            r = self._rows[i]
            r["collided"].append(bool(info["collided"][i]))
            if ended is not None and ended[i]:  # autoreset moved the env on: replay the step's transition
                s = int(transition(bank.succ, bank.class_visible, int(before[i]), r["actions"][-1], 0)[0])
            else:
                s = int(self.env.state[i])
            r["keys"].append(self._key(s))

    def finish(self, metrics: dict, row: int) -> dict:
        """The metric dict of the episode that ended in ``row``, with its ``"steps"``."""
        r = self._rows[row]
        self._rows[row] = None
        if r is None or r["episode_id"] != metrics.get("episode_id"):
            raise RuntimeError(f"recorder lost track of episode {metrics.get('episode_id')!r} in env {row}")
        if len(r["actions"]) != metrics["ep_length"]:
            raise RuntimeError(f"episode {r['episode_id']}: recorded {len(r['actions'])} steps, "
                               f"the env counted {metrics['ep_length']}")
        steps = {k: r[k] for k in ("keys", "actions", "collided", "detected", "target_conf")}
        if r["activations"]:
            steps["activations"] = r["activations"]
        return {**metrics, "steps": steps}


def run_episodes(env: VectorObjectNavEnv, agent: Any, seed: int = 0, record: bool = False) -> list[dict]:
    """Drive ``agent`` until every episode of the env's list has ended; the per-episode metric dicts in order.

    ``record``: add each episode's per-step data under ``"steps"`` (see :class:`StepRecorder`).
    """
    obs, info = env.reset(seed=seed)
    agent.reset(info["active"].copy())
    recorder = StepRecorder(env) if record else None
    if recorder is not None:
        recorder.start(info["active"])
    done: list[dict] = []
    while info["active"].any():
        actions = agent.act(obs)
        if recorder is not None:
            active = env.active.copy()
            before = recorder.before_step(obs, actions, agent)
        obs, _, terminated, truncated, info = env.step(actions)
        if recorder is not None:
            recorder.after_step(before, active, info)
        mask = info.get("_episode_records")
        if mask is not None:
            if recorder is not None:
                done += [recorder.finish(info["episode_records"][i], i) for i in np.flatnonzero(mask).tolist()]
                recorder.start(mask & info["active"])
            else:
                done += [m for m in info["episode_records"][mask]]
            agent.reset(mask & info["active"])
    order = {e.episode_id: k for k, e in enumerate(env.episode_list)}
    return sorted(done, key=lambda m: order.get(m["episode_id"], len(order)))


def use_cells(env: VectorObjectNavEnv, agent: Any) -> bool:
    """Give ``agent`` the maps as cells when it can read them (``read_cells``) and the scenes allow it (compact):
    the same observations, without forming the 100 KB maps (thinking/cells.py). Other agents keep ``image``."""
    if not hasattr(agent, "read_cells") or not env.bank.gives_cells:
        return False
    env.give_cells(True)
    agent.read_cells(env.image_table)
    return True


def use_sensors(env: VectorObjectNavEnv, agent: Any) -> None:
    """Give a model the added sensors its thinkings read (:mod:`mtnav.contracts.sensors`)."""
    cfg = getattr(getattr(agent, "model", None), "cfg", None)
    sensors = getattr(cfg, "sensors", None)
    if callable(sensors):
        env.give_sensors(sensors())


def select_episodes(specs: list[EpisodeSpec], episode_ids: list[str], split: str) -> list[EpisodeSpec]:
    """The specs named by ``episode_ids`` (as the runner names them, ``room/index``), in the order given."""
    by_id = {s.episode_id: s for s in specs}
    missing = [e for e in episode_ids if e not in by_id]
    if missing:
        shown = ", ".join(list(by_id)[:3]) + (" …" if len(by_id) > 3 else "")
        raise OptionError(f"--episode {missing[0]}: no runnable {split} episode has this id "
                         f"(ids are room/index, e.g. {shown})")
    return [by_id[e] for e in episode_ids]


MEMORY_OPTIONS = tuple(MemoryConfig.__dataclass_fields__)  # part of the agent: a checkpoint's own


def eval_task_config(agent: str, options: Iterable[str] | Mapping[str, Any] | None = None) -> TaskConfig:
    """The evaluation task: the paper's rules, R_B only, with ``options`` applied (``key=value`` items or a
    mapping; any option of the ``task`` section of a run's configuration, by path or unique name).

    The memories are part of the agent: a checkpoint trained with another ``history_capacity``,
    ``obstacle_capacity`` or ``tomg_threshold`` is evaluated with the same unless ``options`` says otherwise (the
    metric rules, ``collisions`` and ``seen_threshold``, never come from a checkpoint, so that every model of a
    comparison is scored alike).
    """
    base = TaskConfig(mode="eval", rewards=RewardConfig(meta_ability_episodes=0), memory=_trained_memory(agent))
    return with_items(base, options or (), "--task option")


def _trained_memory(agent: str) -> MemoryConfig:
    """The memories a checkpoint was trained with (the defaults for anything else); a checkpoint stored before the
    task was nested keeps them flat in its training config."""
    if agent in ("random", "oracle") or not Path(agent).is_file():
        return MemoryConfig()
    from mtnav.evaluation.checkpoints import read_payload

    train = (read_payload(Path(agent)).get("extra") or {}).get("train_config") or {}
    nested = (train.get("task") or {}).get("memory") or {}
    stored = {k: v for k, v in {**train, **nested}.items() if k in MEMORY_OPTIONS}
    if train and "obstacle_repeats" not in nested:  # trained before the option: it kept each obstacle once
        stored["obstacle_repeats"] = LEGACY_OBSTACLE_REPEATS
    try:
        return with_items(TaskConfig(), {f"memory.{k}": v for k, v in stored.items()}, "stored memory option").memory
    except OptionError as e:
        raise OptionError(f"{agent}: {e}") from None


def use_zero_shot(env: VectorObjectNavEnv, policy: Any) -> None:
    """A zero-shot model sees its targets through their embeddings only (:mod:`mtnav.env.zeroshot`), with the
    detector of the task's ``zs_detector``."""
    model = getattr(policy, "model", None)
    cfg = getattr(model, "cfg", None)
    if cfg is None or not getattr(cfg, "zero_shot", False):
        return
    from mtnav.models.embeddings import class_embeddings_of
    from mtnav.models.zeroshot import zero_shot_view

    env.set_zero_shot(zero_shot_view(cfg, "eval", env.config.zs_detector, class_embeddings_of(model)))


def evaluate(data: str | Path, agent: str = "random", split: str = "val", episodes: int | None = None,
             out: str | Path | None = None, seed: int = 0, num_envs: int = DEFAULT_NUM_ENVS,
             config: TaskConfig | None = None, record: bool = False,
             episode_ids: list[str] | None = None, task: Iterable[str] | Mapping[str, Any] | None = None,
             lists: str | Path | None = None, sample: bool = False) -> dict:
    """Evaluate ``agent`` (``random``, ``oracle`` or a checkpoint path) on a split; write ``out`` if given.

    ``record``: store each episode's per-step data (``"steps"``, see :class:`StepRecorder`); ``episode_ids``:
    run only these episodes of the split (ids ``room/index``, e.g. ``kitchen/3``); ``task``: evaluation task
    options (:func:`eval_task_config`: ``key=value`` items or a mapping), or ``config`` the whole task;
    ``lists``: a folder of the field's episode lists to run instead of the dataset's own (:func:`load_eval_episodes`);
    ``sample``: a checkpoint's actions are drawn from its policy (seeded) instead of its argmax, the field's way.
    """
    t0 = time.perf_counter()
    dataset = OfflineDataset(data)
    scenes = SceneProvider(dataset)
    specs, account = load_eval_episodes(dataset, scenes, split, episodes, lists)
    if episode_ids is not None:
        specs = select_episodes(specs, list(episode_ids), split)
    cfg = config or eval_task_config(str(agent), task)
    if cfg.mode != "eval":
        raise ValueError("evaluation needs TaskConfig(mode='eval')")
    env = VectorObjectNavEnv(scenes, min(num_envs, len(specs)), config=cfg, episodes=specs)
    ctx = AgentContext(env.num_envs, seed, env.single_observation_space, env.single_action_space, env,
                       greedy=not sample)
    policy = make_agent(agent, ctx)
    use_cells(env, policy)
    use_sensors(env, policy)
    use_zero_shot(env, policy)
    per_episode = run_episodes(env, policy, seed, record=record)
    results = {
        "format": RESULTS_FORMAT, "version": RESULTS_VERSION, "agent": getattr(policy, "name", str(agent)),
        "agent_spec": str(agent), "data": str(dataset.root), "split": split, "seed": seed,
        "episodes_per_room": episodes, "evaluated": len(per_episode), "recorded": record, "sampled": sample,
        **account,
        "config": cfg.to_dict(), **aggregate(per_episode), "episodes": per_episode,
        "wall_time_s": time.perf_counter() - t0,
    }
    if out is not None:
        write_results(out, results)
    return results

