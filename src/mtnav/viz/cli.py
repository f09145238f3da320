"""``mtnav viz``: the paper's Figure 6 (and a GIF) for one episode, or the per-phase summary of a results file.

    mtnav viz CHECKPOINT --data DIR --episode ID [--split val] [--out DIR] [--gif/--no-gif] [--mp4]
    mtnav viz summary RESULTS.json [--out DIR] [--thinkings search,navigation,...] [--scale zscore|raw]

The first runs episode ID (as the eval runner names it, ``room/index``, e.g. ``kitchen/3``) with recording and
writes ``<out>/<room>_<index>.png``, ``.gif`` and the recorded ``.json`` (a results file ``summary`` reads).
Nothing heavy is imported at module level: the console script imports every command group at start-up.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from mtnav.errors import BadFileError, MissingFileError, OptionError

SPLITS = ("val", "test")  # as mtnav.offline.episodes.EPISODE_SPLITS; kept literal so this module imports nothing


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "viz", help="draw an episode's thinking activations over its path (paper Fig. 6), or summarise them",
        description="mtnav viz CHECKPOINT --data DIR --episode ID: run one evaluation episode with recording and "
                    "draw each thinking's activation above its path (PNG) and an animation (GIF). "
                    "mtnav viz summary RESULTS.json: which thinking leads in the search and navigate phases over "
                    "episodes recorded by evaluate(..., record=True) (table, JSON and bar chart).")
    p.add_argument("what", nargs="+", metavar="CHECKPOINT | summary RESULTS.json | curves LABEL=RUN[,RUN...]",
                   help="a model checkpoint; or 'summary' and a recorded results JSON; or 'curves' and one "
                        "LABEL=RUN_DIR[,RUN_DIR...] per setting (its seeds), for validation curves against steps")
    p.add_argument("--data", metavar="DIR", help="dataset folder (episode mode)")
    p.add_argument("--episode", metavar="ID", help="episode id as the eval runner names it, e.g. kitchen/3")
    p.add_argument("--split", default="val", choices=SPLITS, help="which episode lists (default val)")
    p.add_argument("--out", default=".", metavar="DIR", help="folder to write into (default: here)")
    p.add_argument("--gif", action=argparse.BooleanOptionalAction, default=True, help="also write the GIF")
    p.add_argument("--mp4", action="store_true", help="also write an MP4 (needs imageio-ffmpeg)")
    p.add_argument("--fps", type=float, default=4.0, help="frames per second of the animation")
    p.add_argument("--thinkings", default=None, metavar="A,B",
                   help="only these thinkings (comma-separated; default all recorded)")
    p.add_argument("--scale", default="zscore", choices=("zscore", "raw"),
                   help="summary: compare thinkings standardised per episode (default) or raw")
    p.add_argument("--metric", default="success", help="curves: the validation metric to draw (default success)")
    p.set_defaults(func=run)


def _thinkings(args: argparse.Namespace) -> list[str] | None:
    if args.thinkings is None:
        return None
    names = [t.strip() for t in args.thinkings.split(",") if t.strip()]
    if not names:
        raise OptionError("--thinkings: give at least one name")
    return names


def file_stem(episode_id: str) -> str:
    """A file name for an episode id (``kitchen/3`` -> ``kitchen_3``)."""
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in episode_id)


def run(args: argparse.Namespace) -> int:
    if args.what[0] == "curves":
        return run_curves(args.what[1:], Path(args.out), args.metric)
    if args.what[0] == "summary":
        if len(args.what) != 2:
            raise OptionError("usage: mtnav viz summary RESULTS.json [--out DIR]")
        return run_summary(Path(args.what[1]), Path(args.out), _thinkings(args), args.scale)
    if len(args.what) != 1:
        raise OptionError(f"one checkpoint expected, got {len(args.what)} arguments ({' '.join(args.what)})")
    if args.data is None or args.episode is None:
        raise OptionError("--data DIR and --episode ID are required to draw an episode")
    return run_episode(Path(args.what[0]), args)


def run_episode(checkpoint: Path, args: argparse.Namespace) -> int:
    """Run one episode with recording and draw it."""
    if not checkpoint.is_file():
        raise MissingFileError(f"CHECKPOINT {checkpoint}: no such checkpoint file")
    if args.fps <= 0:
        raise OptionError(f"--fps must be > 0, got {args.fps}")
    from mtnav.evaluation.results import write_results
    from mtnav.evaluation.runner import evaluate
    from mtnav.offline.reader import OfflineDataset
    from mtnav.viz.episode import RecordedEpisode, scene_map
    from mtnav.viz.trajectory import save_episode_png

    if args.mp4:
        from mtnav.viz.video import mp4_available

        if not mp4_available():
            raise OptionError("--mp4 needs imageio's ffmpeg backend (pip install imageio-ffmpeg); use --gif")
    results = evaluate(args.data, agent=str(checkpoint), split=args.split, episode_ids=[args.episode],
                       num_envs=1, record=True)
    ep = RecordedEpisode.from_dict(results["episodes"][0], f"episode {args.episode}")
    scene = scene_map(OfflineDataset(args.data).open_scene(ep.scene, with_features=False))
    out = Path(args.out)
    stem = out / file_stem(ep.episode_id)
    written = [write_results(stem.with_suffix(".json"), results),
               save_episode_png(stem.with_suffix(".png"), ep, scene, _thinkings(args))]
    if args.gif or args.mp4:
        from mtnav.viz.video import save_episode_video

        for suffix, wanted in ((".gif", args.gif), (".mp4", args.mp4)):
            if wanted:
                written.append(save_episode_video(stem.with_suffix(suffix), ep, scene, fps=args.fps))
    outcome = "success" if ep.success else "failure"
    print(f"{ep.episode_id} ({ep.scene}, target {ep.target}): {outcome} in {ep.length} steps, "
          f"first seen at {ep.first_seen if ep.first_seen >= 0 else 'never'}")
    for path in written:
        print(f"wrote {path}")
    return 0


def run_summary(path: Path, out: Path, thinkings: list[str] | None, scale: str) -> int:
    """The per-phase table of a recorded results file: printed, and written as JSON and a bar chart."""
    import json

    from mtnav.evaluation.results import write_results
    from mtnav.viz.activations import format_summary, phase_summary, save_summary_png

    if not path.is_file():
        raise MissingFileError(f"RESULTS {path}: no such file")
    try:
        results = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise BadFileError(f"{path}: not a JSON results file ({e})") from None
    if not isinstance(results, dict) or not isinstance(results.get("episodes"), list):
        raise BadFileError(f"{path}: not an mtnav eval results file (no 'episodes' list)")
    table = phase_summary(results["episodes"], thinkings, scale, where=str(path))
    print(format_summary(table))
    stem = out / f"{path.stem}_phases"
    for written in (write_results(stem.with_suffix(".json"), table), save_summary_png(stem.with_suffix(".png"), table)):
        print(f"wrote {written}")
    return 0


def run_curves(items: list[str], out: Path, metric: str) -> int:
    """``mtnav viz curves LABEL=RUN[,RUN...] ... --out FILE.png``: the curves, and their data as FILE.json."""
    import json

    from mtnav.fileio import atomic_write_text
    from mtnav.viz.curves import learning_curves

    if not items:
        raise OptionError("usage: mtnav viz curves LABEL=RUN_DIR[,RUN_DIR...] ... --out FILE.png")
    runs: dict[str, list[Path]] = {}
    for item in items:
        label, sep, dirs = item.partition("=")
        if not sep or not label or not dirs:
            raise OptionError(f"curves: want LABEL=RUN_DIR[,RUN_DIR...], got {item!r}")
        folders = [Path(d) for d in dirs.split(",") if d]
        missing = [str(f) for f in folders if not (f / "metrics" / "val.jsonl").is_file()]
        if missing:
            raise MissingFileError(f"curves {label}: no metrics/val.jsonl in {', '.join(missing)}")
        runs[label] = folders
    png = out if out.suffix == ".png" else out / "curves.png"
    path, data = learning_curves(png, runs, metric)
    atomic_write_text(png.with_suffix(".json"), json.dumps({"metric": metric, "curves": data}, indent=1))
    for label, c in data.items():
        pts = ", ".join(f"{s}: {m:.1f}" for s, m in zip(c["steps"], c["mean"]))
        print(f"{label} ({c['seeds']} seeds): {pts}")
    print(f"curves: {path}")
    return 0
