"""``harness train``: train the SNAC critic of an aircraft and store it as a versioned artifact.

The artifact (``<key>.npz`` weights, ``<key>.json`` metadata; the key names the
aircraft, its data hash and the settings hash, :func:`controllers.snac.artifact_key`)
is written to the user cache atomically: each file goes to a temporary file in
the same directory, is flushed to disk and renamed, weights first, so the
metadata that makes an artifact visible never points at missing weights.
An existing artifact that verifies is reused unless ``--force``.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from aircraft_models.aircraft import available_aircraft, load_aircraft
from controllers.snac import (
    CACHE_ENV,
    CriticArtifactError,
    SNACSettings,
    artifact_key,
    artifact_payload,
    cache_dir,
    critic_settings,
    read_artifact,
    search_dirs,
)
from harness.errors import UserError
from harness.provenance import versions
from harness.report.output import write_atomic

__all__: list[str] = []  # the command line (harness train) only

#: training is the one command that needs torch, which the default install leaves out
TRAIN_EXTRA = "pip install 'snac-ndi-harness[train]'"


def _require_torch() -> None:
    """Refuse in one line, before anything is read or written, when torch (the ``[train]`` extra) is missing."""
    import importlib.util

    try:
        found = importlib.util.find_spec("torch") is not None
    except (ImportError, ValueError):  # a broken or blocked torch
        found = False
    if not found:
        raise UserError(f"harness train needs torch, which is not installed: install the [train] extra: {TRAIN_EXTRA}")


def register_cli(subparsers) -> None:
    """Add the ``train`` subcommand to the command line's subparsers."""
    p = subparsers.add_parser("train", help="train the SNAC critic of an aircraft (offline, Sec. III.A)")
    p.add_argument("--aircraft", required=True, help=f"one of {', '.join(available_aircraft())}, or a path")
    p.add_argument("--force", action="store_true", help="retrain even if a matching artifact exists")
    p.add_argument("--seed", type=int, default=None, help=f"training seed (default {SNACSettings().seed})")
    p.add_argument("--out-cache", metavar="DIR",
                   help=f"cache root to write to (default ${CACHE_ENV} or ~/.cache/snac-ndi-harness); "
                        "the artifact goes to DIR/snac/")
    p.set_defaults(func=cmd_train)


def _check_writable(d: Path) -> None:
    """Refuse a cache the artifact could not be written to, before training: create the missing
    folders and a temporary file as a probe, then remove what the probe created."""
    import tempfile

    missing, p = [], d.absolute()
    while not p.exists() and p != p.parent:
        missing.append(p)
        p = p.parent
    try:
        for m in reversed(missing):
            m.mkdir()
        with tempfile.TemporaryFile(dir=d):
            pass
    except OSError as exc:
        raise UserError(f"{d}: cannot write the trained critic here ({exc.strerror or exc}); nothing trained") from None
    finally:
        for m in missing:
            try:
                m.rmdir()
            except OSError:
                pass


def cmd_train(args: argparse.Namespace) -> int:
    """``harness train``: train (or reuse) the SNAC critic of an aircraft; returns the exit code."""
    _require_torch()
    aircraft = load_aircraft(args.aircraft)
    settings = critic_settings(aircraft)
    if args.seed is not None:
        settings = settings.model_copy(update={"seed": args.seed})
    key = artifact_key(aircraft, settings)
    out_dir = (Path(args.out_cache) / "snac") if args.out_cache else cache_dir()
    if not args.force:
        for d in dict.fromkeys([out_dir, *search_dirs()]):
            path = d / f"{key}.json"
            if not path.exists():
                continue
            try:
                read_artifact(path, aircraft, settings)
            except CriticArtifactError as exc:
                print(f"existing artifact refused, retraining: {exc}", file=sys.stderr)
                continue
            print(f"reusing the trained critic {path} (same aircraft data and settings; --force retrains)")
            return 0

    _check_writable(out_dir)  # before minutes of training, not after
    try:
        from controllers.snac_training import TrainingError, train_critic  # torch: only when training
    except ImportError as exc:  # found above, but it does not import
        raise UserError(f"harness train: torch does not import ({exc}); reinstall the [train] extra: "
                        f"{TRAIN_EXTRA}") from None
    from harness.progress import progress_bar

    stages = settings.stages
    # one step per stage, the pre-training first: the bar reads "stage k of N" and estimates the time left
    with progress_bar(len(stages) + 1, f"SNAC {aircraft.name}", unit="stage", average=True) as bar:

        def progress(label: str, c: float, cycle: int, done: bool) -> None:
            bar.set_postfix_str(f"{label} cycle {cycle}", refresh=False)
            bar.update(1 if done else 0)  # 0: the cycle and the elapsed time shown, at the bar's own pace

        try:
            trained = train_critic(aircraft, settings, progress=progress)
        except TrainingError as exc:
            raise UserError(f"training the SNAC critic of {aircraft.name} failed, nothing written: {exc}") from None
    meta = dict(trained.metadata, versions=versions())
    npz, doc = artifact_payload(trained.weights, aircraft, settings, meta)
    npz_path, json_path = out_dir / f"{key}.npz", out_dir / f"{key}.json"
    write_atomic(npz_path, npz)
    write_atomic(json_path, doc.encode())
    last = trained.metadata["stages"][-1]
    print(f"trained the SNAC critic of {aircraft.name} in {trained.metadata['wall_time_s']:.1f} s: "
          f"{len(stages)} telescopic stages up to |X|_inf <= {stages[-1]:g}, last stage estimated error "
          f"{last['estimated_error']:.1e} (tolerance {settings.tolerance:.0e}), Bellman residual "
          f"{last['bellman_residual']:.1e}")
    print(f"artifact: {json_path}")
    return 0
