"""The README's table of what differs from the paper, made from the code's own defaults.

Each row names the defaults it describes (:class:`Row` ``checks``: an option and the value the row states). The
suite checks every stated value against the code (:func:`stale_rows`) and the README's table against
:func:`table`, so a changed default fails the suite until its row is changed too and the README regenerated:

    python -m mtnav.report.differences README.md   # rewrite the table between its markers
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

BEGIN = "<!-- differences: made by `python -m mtnav.report.differences README.md`; do not edit by hand -->"
END = "<!-- differences: end -->"


@dataclass(frozen=True)
class Row:
    where: str
    paper: str
    ours: str
    switch: str
    checks: tuple[tuple[str, Any], ...] = ()  # (option, the default this row states), see default_of


def default_of(option: str) -> Any:
    """The code's default of ``option``, named ``scope.name``: ``model`` (the MT model), ``train`` (the task and
    run options every preset shares), ``paper`` / ``quick`` (a training preset), ``task``, ``rewards``,
    ``memory`` (the training task) or ``build`` (``mtnav data build``)."""
    scope, _, name = option.partition(".")
    if scope == "model":
        from mtnav.config.model_presets import preset_config

        return getattr(preset_config("mt"), name)
    if scope in ("paper", "quick", "train"):
        from mtnav.config.options import flat
        from mtnav.config.train import TrainConfig, run_tree
        from mtnav.config.train_presets import train_config

        cfg = TrainConfig(total_steps=1) if scope == "train" else train_config(scope)
        found = [v for path, v in flat(run_tree(cfg)[0]).items() if path.rpartition(".")[2] == name]
        if len(found) != 1:
            raise KeyError(f"differences: {option!r} names {len(found)} options of the run config")
        return found[0]
    if scope in ("task", "rewards", "memory"):
        from mtnav.config.task import TaskConfig

        task = TaskConfig()
        return getattr({"task": task, "rewards": task.rewards, "memory": task.memory}[scope], name)
    if scope == "build":
        from mtnav.offline.build import BuildOptions

        return getattr(BuildOptions(), name)
    raise KeyError(f"differences: unknown option scope in {option!r}")


ROWS: tuple[Row, ...] = (
    Row("perception", "ResNet-18 / DETR on rendered frames",
        "features computed from the real scene geometry: AI2-THOR's visibility, DETR-like detections with misses, "
        "noise and false positives, a 512×7×7 map coding class and depth per view cell",
        "`mtnav data build --source live` (the simulator), or a downloaded `Scene_Data`"),
    Row("reachable grids", "the simulator's `GetReachablePositions`",
        "the real grids of the `alfworld` wheel (ai2thor 2.1's `GetReachablePositions`) fitted to the 5.0 objects; "
        "reconstructed from object boxes where a scene has none (RoboTHOR), with interior walls only when given "
        "known-free cells (else paths and sight cross them; the report says which)",
        "`mtnav data build --grids reconstructed`, `--reachable FILE`; `mtnav report --free-cells FILE`",
        (("build.grids", "auto"),)),
    Row("simulator version", "episodes and scenes of ai2thor 2.0.2",
        "objects of ai2thor 5.0 (`procthor`'s metadata); the released episodes' starts snapped to the nearest state, "
        "goals resolved by type, and counted", "—"),
    Row("success", "Done within 1.5 m of a goal instance that the agent \"correctly detects\"",
        "Done while a goal instance is visible by the simulator's rule (`GetAllVisibleSimObjPhysics`: its box within "
        "1.5 m of the agent's vertical axis, any of its points in the frame with a clear ray); a detection is not "
        "required, as in the field's code",
        "`mtnav data build --visibility sphere` (a clear point within 1.5 m of the camera, the earlier rule)",
        (("build.visibility", "capsule"),)),
    Row("the Done gate", "silent",
        "every model multiplies its Done logit by 0.58 × the target class's detection confidence (0 when the target "
        "is not detected), as the release's models do",
        "`done_gate=boost` (× (1 + 0.58 c), the earlier rule), `done_gate=off`; `intuition_target=true` gives the "
        "Baseline SAVN/HOZ/DOA's target embedding tiled over the 7×7 map",
        (("model.done_gate", "release"), ("model.done_logit_scale", 0.58), ("model.intuition_target", False))),
    Row("TOMG admission", "a node per sighting of the target", "a node when the target's confidence exceeds 0.4, as "
        "the release's", "`tomg_threshold=C`", (("train.tomg_threshold", 0.4),)),
    Row("dropout", "0.3 after the intuition, search and navigation encoders (the release: 0.35)",
        "0.3, in every preset", "`dropout=P`", (("model.dropout", 0.3), ("quick.dropout", 0.3))),
    Row("R_MA window", "the first 0.2M of 3M training episodes",
        "the same share of every run: the first 1/15 of `total_episodes` (`paper`: 200,000), or the episodes started "
        "in the first 1/15 of `total_steps` (`quick`: 133,333 steps)", "`rma_episodes=N` (fixed), `rma=off|all`",
        (("model.rma_episodes", 0), ("model.rma", "early"), ("paper.total_episodes", 3_000_000))),
    Row("training goals", "silent (the release draws an object of a target type seen in the scene)",
        "per visible instance of the target classes reachable from the start, as the release; the built episode "
        "lists too", "`goals=class` (uniform per class)", (("train.goals", "instance"), ("task.goals", "instance"))),
    Row("egocentric memories", "eq. 3: translation only", "the same", "`egocentric_frame=heading` (also rotate into "
        "the heading)", (("model.egocentric_frame", "translation"),)),
    Row("MoveAhead bonus", "\"if the agent outputs MoveAhead\"", "the same, a MoveAhead that bumps included",
        "`move_ahead_on_collision=false`", (("train.move_ahead_on_collision", True),)),
    Row("CP and R_o", "collisions with obstacles", "failed MoveAheads only", "`collisions=any` (a failed "
        "LookUp/LookDown too)", (("train.collisions", "move_ahead"),)),
    Row("R_s", "target \"correctly identified in the field of view\"",
        "a detection above 0.4 of a target that is visible (the visibility map is the offline format's only ground "
        "truth, so a true detection out of range does not pay)", "`search_reward=detected` (any detection)",
        (("train.search_reward", "correct"),)),
    Row("\"navigate to\" phase (SSR, NSNPL, R_n)", "from \"the first target-visible frame\"",
        "the first frame whose target detection exceeds 0.4 (MT's TOMG threshold) or from which the target is "
        "visible", "`seen_threshold=C`", (("train.seen_threshold", 0.4),)),
    Row("exploration memory", "every visited node", "every state of the longest episode (201)",
        "`history_capacity=N` (a FIFO; 100 was the earlier default)", (("train.history_capacity", 0),)),
    Row("obstacle memory", "every known unreachable node (the release: a node at every failed move)",
        "the 32 most recent bumps, a wall hit again included, as the release", "`obstacle_capacity=N`, "
        "`obstacle_repeats=false` (each cell once, the earlier rule)",
        (("train.obstacle_capacity", 32), ("train.obstacle_repeats", True))),
    Row("REP", "appendix: (L − distinct states) / L",
        "the same, as `rep`; `rep_path` = revisits by moves only / L is reported beside it (the paper's own tables "
        "fit `rep_path` better: its baseline has REP 5.28 < CP 12.74, impossible under its formula)",
        "both are always in the results"),
    Row("TAMSA", "H = Σ_j TCN_j, no normalisation stated", "softmax of H over the valid sightings",
        "`tamsa_norm=none`", (("model.tamsa_norm", "softmax"),)),
    Row("navigation target gate F_E", "\"channel-wise activation\" (DAT: ReLU)", "sigmoid (SE-Net's gate)", "—"),
    Row("DOA attention (search thinking)", "DOA's graph with ReLU keys, image attention and action embedding",
        "DOA's intrinsic + view-adaptive graph with linear keys (folded into the query), no image-attention branch "
        "or action embedding (as MT drops them)", "—"),
    Row("critic", "peers: 512 → 64 → 1, no nonlinearity", "512 → 64 → ReLU → 1", "`critic_relu=false`",
        (("model.critic_relu", True),)),
    Row("trainer", "A3C, 18 workers, losses summed; the release's shared Adam (amsgrad, eps 1e-3), lr 1e-4, "
        "rollouts of up to 50 steps, GAE λ 1, gradient clip 100",
        "`paper` preset: batched A2C, 32 envs × 20 steps, Adam (eps 1e-5) lr 7e-4, GAE λ 0.95, clip 10, bf16 matmuls "
        "where fast (see [Training](docs/training.md) for the study behind the schedule)",
        "`trainer=a3c workers=18 lr=1e-4 adam_eps=1e-3 amsgrad=true gae_lambda=1 max_grad_norm=100`, "
        "`precision=fp32`",
        (("paper.trainer", "a2c"), ("paper.num_envs", 32), ("paper.rollout", 20), ("paper.lr", 7e-4),
         ("paper.adam_eps", 1e-5), ("paper.amsgrad", False), ("paper.gae_lambda", 0.95),
         ("paper.max_grad_norm", 10.0), ("train.a3c_rollout", 50))),
    Row("zero-shot classes", "18/4 and 14/8 splits, classes not listed",
        "our splits, one/two goal classes per room type (`mtnav.models.zeroshot`); checkpoints chosen on seen-class "
        "val episodes only", "`zs_split`", (("model.zs_split", "18/4"),)),
    Row("zero-shot detector", "unseen classes \"cannot be recognized by detectors\" during training",
        "never detected while training; at evaluation reported by name (an open-vocabulary detector), but never "
        "marked as the target: the agent reads its target through the embedding's similarities only",
        "`zs_detector=blind` (never detected at evaluation either)", (("train.zs_detector", "open"),)),
    Row("checkpoint selection", "peers select on test", "on val; test is for final numbers", "—"),
    Row("evaluation episodes", "the first 250 of each room type (1,000)",
        "all episodes of the lists unless `--episodes N`; `mtnav report quick` uses 125 a room type",
        "`mtnav eval --episodes 250`"),
    Row("episode time", "seconds per episode in the simulator",
        "our batched evaluation's wall time per episode: not comparable", "—"),
    Row("RoboTHOR test", "60 train / 15 val apartments; the 15 val ones reported",
        "checkpoints chosen on the 5 Val1 apartments (the val split), the 10 Val2-3 apartments reported (the test "
        "split): selection never sees a reported episode", "—"),
)


def stale_rows(rows: tuple[Row, ...] = ROWS) -> list[str]:
    """``"where: option is X in the code, the row says Y"`` for every stated default the code contradicts."""
    out = []
    for row in rows:
        for option, stated in row.checks:
            actual = default_of(option)
            if actual != stated:
                out.append(f"{row.where}: {option} is {actual!r} in the code, the row says {stated!r}")
    return out


def table(rows: tuple[Row, ...] = ROWS) -> str:
    lines = ["| where | the paper (or its release) | mtnav's default | switch |", "|---|---|---|---|"]
    lines += [f"| {r.where} | {r.paper} | {r.ours} | {r.switch} |" for r in rows]
    return "\n".join(lines)


def block() -> str:
    return f"{BEGIN}\n{table()}\n{END}"


def readme_block(text: str, path: str | Path = "README.md") -> str:
    """The generated block as it stands in ``text``; an error naming ``path`` when its markers are missing."""
    start, end = text.find(BEGIN), text.find(END)
    if start < 0 or end < start:
        raise ValueError(f"{path}: no differences table between its markers ({BEGIN!r} ... {END!r})")
    return text[start:end + len(END)]


def rewrite(path: str | Path) -> bool:
    """Replace the table in ``path``; True when it changed."""
    from mtnav.fileio import atomic_write_text

    path = Path(path)
    text = path.read_text()
    new = text.replace(readme_block(text, path), block())
    if new != text:
        atomic_write_text(path, new)
    return new != text


def main(argv: list[str]) -> int:
    stale = stale_rows()
    if stale:
        print("stale rows (change the row to the code's default first):\n  " + "\n  ".join(stale), file=sys.stderr)
        return 1
    if not argv:
        print(table())
        return 0
    print(f"{argv[0]}: {'rewritten' if rewrite(argv[0]) else 'up to date'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
