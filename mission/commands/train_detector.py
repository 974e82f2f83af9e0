"""``cone-mission train-detector [--out DIR] [--epochs N] [--seed S] [--ship]``

Trains the ``learned`` cone detector (torch, CPU) on ``../shared/data/cones-train`` (real,
yellow) and synthetic frames of all five colours from the project's renderer, validates each
epoch on ``../shared/data/cones`` (never trained on) and on held-out rendered frames, and
exports ONNX. ``--ship`` copies the ONNX and the training summary into perception/models/.
Needs the ``train`` extra (``pip install ".[train]"``: torch==2.13.0); without it: exit 2.
"""
from __future__ import annotations

import argparse
import shutil
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    from mission.detector_training.train import TrainConfig
    d = TrainConfig()
    p = subparsers.add_parser("train-detector", help="train the learned cone detector (needs torch)",
                              description=__doc__.splitlines()[2].strip())
    p.add_argument("--out", default=d.out, metavar="DIR", help=f"output folder (default {d.out})")
    p.add_argument("--train-data", default=d.train_data, metavar="DIR", help="YOLO folder of training photos")
    p.add_argument("--val-data", default=d.val_data, metavar="DIR", help="YOLO folder of the validation photos")
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--epochs", type=int, default=d.epochs)
    p.add_argument("--samples-per-epoch", type=int, default=d.samples_per_epoch)
    p.add_argument("--batch", type=int, default=d.batch)
    p.add_argument("--crop", type=int, default=d.crop, help="training crop size (px, multiple of 32)")
    p.add_argument("--synth-frames", type=int, default=d.synth_frames, help="synthetic frames rendered")
    p.add_argument("--heldout-frames", type=int, default=d.heldout_frames)
    p.add_argument("--threads", type=int, default=d.threads, help=f"torch threads (default {d.threads}; the batches are augmented on one more thread)")
    p.add_argument("--real-limit", type=int, default=0, help=argparse.SUPPRESS)
    p.add_argument("--val-limit", type=int, default=0, help=argparse.SUPPRESS)
    p.add_argument("--cache", default="", metavar="DIR", help="keep the rendered synthetic frames here for later runs")
    p.add_argument("--val-every", type=int, default=d.val_every, metavar="N", help="validate every N epochs (and the last)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--export-from", metavar="WEIGHTS.pt", default=None,
                   help="no training: export these weights (a state_dict) to OUT/cone_detector.onnx")
    p.add_argument("--finish-from", metavar="WEIGHTS.pt", default=None,
                   help="no epochs: run the final stage (precise BN, validation, export) on these last-epoch weights")
    p.add_argument("--ema-decay", type=float, default=d.ema_decay,
                   help=f"decay of the weights' moving average that is validated and shipped (default {d.ema_decay}; 0: none)")
    p.add_argument("--box-iou-weight", type=float, default=d.box_iou_weight, metavar="W",
                   help=f"weight of a GIoU box loss beside the L1 one (default {d.box_iou_weight}: none)")
    p.add_argument("--box-head", type=int, default=d.box_head, metavar="C",
                   help="channels of a 3 x 3 head conv of the offsets and sizes' own "
                        f"(default {d.box_head}: they share the heatmap's head, as the shipped model does)")
    p.add_argument("--width", type=int, default=d.width, metavar="C",
                   help=f"channels of the first stage; the later stages scale with it (default {d.width}, the "
                        "shipped model; the time per frame grows about with its square)")
    p.add_argument("--real-fraction", type=float, default=d.real_fraction, metavar="F",
                   help=f"share of the real photos among the training crops (default {d.real_fraction}; "
                        "the rest are rendered frames)")
    p.add_argument("--bn-batches", type=int, default=d.bn_batches, help="precise-BN batches after training")
    p.add_argument("--ship", action="store_true",
                   help="copy the ONNX and summary into perception/models/ (the packaged model)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from perception.errors import PerceptionInputError
    try:
        import torch  # noqa: F401
    except ImportError:
        raise PerceptionInputError('torch is not installed: pip install ".[train]" (torch==2.13.0)',
                                   field="train-detector") from None
    from mission.detector_training.train import TrainConfig, train
    if args.crop % 32 or args.crop < 64:
        raise PerceptionInputError(f"expected a multiple of 32 >= 64, got {args.crop}", field="--crop")
    if not 0 <= args.seed <= 9999:
        raise PerceptionInputError(f"expected 0..9999 (held-out rendered frames use other seeds), got {args.seed}",
                                   field="--seed")
    if not 0.0 <= args.ema_decay < 1.0:
        raise PerceptionInputError(f"expected 0 <= decay < 1, got {args.ema_decay}", field="--ema-decay")
    if not 0.0 <= args.box_iou_weight <= 100.0:
        raise PerceptionInputError(f"expected 0..100, got {args.box_iou_weight}", field="--box-iou-weight")
    if not 0 <= args.box_head <= 256:
        raise PerceptionInputError(f"expected 0..256 channels, got {args.box_head}", field="--box-head")
    if not 4 <= args.width <= 128:
        raise PerceptionInputError(f"expected 4..128 channels, got {args.width}", field="--width")
    if not 0.0 <= args.real_fraction <= 1.0:
        raise PerceptionInputError(f"expected 0..1, got {args.real_fraction}", field="--real-fraction")
    for name in ("epochs", "samples_per_epoch", "batch"):
        if getattr(args, name) < 1:
            raise PerceptionInputError(f"expected >= 1, got {getattr(args, name)}", field="--" + name.replace("_", "-"))
    cfg = TrainConfig(out=args.out, train_data=args.train_data, val_data=args.val_data, seed=args.seed,
                      epochs=args.epochs, samples_per_epoch=args.samples_per_epoch, batch=args.batch,
                      crop=args.crop, synth_frames=args.synth_frames, heldout_frames=args.heldout_frames,
                      threads=args.threads, real_limit=args.real_limit, val_limit=args.val_limit,
                      progress=not args.no_progress, cache=args.cache, val_every=max(1, args.val_every),
                      bn_batches=max(0, args.bn_batches), ema_decay=args.ema_decay,
                      box_iou_weight=args.box_iou_weight, box_head=args.box_head,
                      real_fraction=args.real_fraction, width=args.width)
    if not (Path(cfg.train_data) / "images").is_dir():
        raise PerceptionInputError("no images/ folder here", file=cfg.train_data, field="--train-data")
    if args.export_from:
        return export_only(args.export_from, Path(cfg.out))
    if args.finish_from:
        from mission.detector_training.train import finish_from
        summary = finish_from(cfg, args.finish_from)
    else:
        summary = train(cfg)
    if args.ship:
        from perception.detectors.learned import MODEL_DIR
        for name in ("cone_detector.onnx", "cone_detector.pt"):
            shutil.copyfile(Path(cfg.out) / name, MODEL_DIR / name)
        shutil.copyfile(Path(cfg.out) / "summary.json", MODEL_DIR / "cone_detector_training.json")
        print(f"shipped: {MODEL_DIR / 'cone_detector.onnx'} and .pt")
    return 0 if summary else 1


def export_only(weights: str, out: Path) -> int:
    """Re-export a state_dict to ONNX and print the torch/OpenCV agreement."""
    from mission.detector_training.synth import make_frame
    from mission.detector_training.torch_detector import TorchDetector
    from mission.detector_training.train import export_onnx, onnx_agreement
    det = TorchDetector(weights)
    out.mkdir(parents=True, exist_ok=True)
    export_onnx(det.model.net, out / "cone_detector.onnx")
    from mission.detector_training.train import HELDOUT_SEED0
    agree = onnx_agreement(out / "cone_detector.onnx", det.model.net, [make_frame(HELDOUT_SEED0 + i).bgr for i in range(8)])
    print(f"exported {out / 'cone_detector.onnx'}: torch vs OpenCV {agree}")
    return 0
