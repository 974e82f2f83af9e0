"""Training run of the cone detector: data, loop, per-epoch validation, ONNX export.

``train(TrainConfig(...))`` (``cone-mission train-detector``) writes into ``out``:

- ``cone_detector.pt`` (state_dict; load with ``torch.load(..., weights_only=True)``) and
  ``cone_detector.onnx`` (opset 13, torch's TorchScript-based exporter, input ``images``
  (1, 3, 416, 416), run by OpenCV at any (1, 3, H, W) RGB 0..1 with H, W multiples of 32, output ``out`` (1, 10, H/4, W/4));
- ``metrics.json``: per epoch the training loss and the validation numbers (AP50, recall,
  precision, colour accuracy; perception.metrics) on ``ven`` and ``fsc`` of the validation set
  and on held-out rendered frames (seeds never used in training);
- ``training_curve.png``: loss and validation AP50 per epoch;
- ``summary.json``: the configuration, data counts, versions, wall time, the final metrics and
  the torch/OpenCV agreement of the exported model.

The validation set (``../shared/data/cones``) is only evaluated, never trained on, and the
shipped model is the last epoch's (no selection on it). Deterministic for a seed and a thread
count: fixed data order and augmentation (numpy Generators seeded per sample), torch's
deterministic algorithms, no data-loader workers.
"""
from __future__ import annotations

import json
import math
import platform
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence

import cv2
import numpy as np

from mission.detector_training import data as D
from mission.detector_training.synth import make_frame

SYNTH_VERSION = 3                # bump when synth.py changes what a seed renders (cache key)
HELDOUT_SEED0 = 1_000_000_000    # held-out rendered frames: seeds from here; training uses seed * 100000 + i below it
ROOT = Path(__file__).resolve().parents[2]


@dataclass
class TrainConfig:
    out: str = "detector-run"
    train_data: str = str(ROOT.parent / "shared" / "data" / "cones-train")
    val_data: str = str(ROOT.parent / "shared" / "data" / "cones")
    seed: int = 13
    epochs: int = 40
    samples_per_epoch: int = 4096
    batch: int = 16
    crop: int = 224
    synth_frames: int = 1600
    real_fraction: float = 0.5
    real_recolour: float = 0.5     # chance each real (yellow) cone is repainted another colour
    real_hue_shift: Sequence[float] = (5.0, 11.0)   # amber -> yellow (OpenCV hue units)
    lr: float = 2e-3
    width: int = 16
    threads: int = 1
    heldout_frames: int = 100
    real_limit: int = 0          # only the first N real images (tests)
    val_limit: int = 0           # only the first N validation images per source (tests)
    val_every: int = 5
    progress: bool = True
    cache: str = ""              # folder for the rendered synthetic frames (reused across runs)
    bn_batches: int = 64         # precise-BN batches after the last epoch (0: none)
    ema_decay: float = 0.999     # exponential moving average of the weights, validated and shipped (0: none)
    box_iou_weight: float = 0.0  # weight of a GIoU box loss at the centre cells (TTFNet; 0: L1 only)
    box_head: int = 0            # channels of a separate 3 x 3 head conv for offsets and sizes (0: shared head)


class Progress:
    """A one-line progress bar on stderr (no dependency)."""

    def __init__(self, total: int, label: str, enabled: bool = True):
        self.total, self.label, self.enabled = max(int(total), 1), label, enabled
        self.t0 = time.perf_counter()

    def update(self, done: int, extra: str = "") -> None:
        if not self.enabled:
            return
        frac = min(done / self.total, 1.0)
        el = time.perf_counter() - self.t0
        eta = el / frac * (1 - frac) if frac > 0 else 0.0
        bar = "#" * int(24 * frac) + "." * (24 - int(24 * frac))
        sys.stderr.write(f"\r{self.label} [{bar}] {done}/{self.total} {extra} {el:5.0f}s eta {eta:4.0f}s ")
        sys.stderr.flush()
        if done >= self.total:
            sys.stderr.write("\n")


def _synth_items(cfg: TrainConfig) -> List[D.Item]:
    """The synthetic training frames (seeds ``seed * 100000 + i``), kept PNG-encoded in memory;
    with ``cache`` set, also stored there and read back on the next run (same frames)."""
    bar = Progress(cfg.synth_frames, "rendering synthetic frames", cfg.progress)
    cache = Path(cfg.cache) if cfg.cache else None
    if cache is not None:
        cache.mkdir(parents=True, exist_ok=True)
    items = []
    for i in range(cfg.synth_frames):
        seed = cfg.seed * 100_000 + i
        hit = cache / f"synth{SYNTH_VERSION}_{seed}.npz" if cache is not None else None
        if hit is not None and hit.is_file():
            z = np.load(hit, allow_pickle=False)
            png, boxes, classes, ignore = z["png"], z["boxes"], z["classes"], z["ignore"]
        else:
            f = make_frame(seed)
            ok, png = cv2.imencode(".png", f.bgr, [cv2.IMWRITE_PNG_COMPRESSION, 1])
            boxes, classes, ignore = f.boxes, f.classes, f.ignore
            if hit is not None:
                np.savez(hit, png=png, boxes=boxes, classes=classes, ignore=ignore)
        items.append(D.Item(png, boxes, classes, ignore, (0.0, 0.0), (0.6, 1.5), f"synth{i}"))
        bar.update(i + 1)
    return items


def _decode_item(item: D.Item) -> D.Item:
    if item.bgr.ndim == 1:   # PNG bytes
        return D.Item(cv2.imdecode(item.bgr, cv2.IMREAD_COLOR), item.boxes, item.classes, item.ignore,
                      item.hue_shift, item.scale, item.name)
    return item


def validation_sets(cfg: TrainConfig) -> Dict[str, list]:
    """name -> [(bgr, [GroundTruth])]: ``ven``, ``fsc`` (the validation set), ``rendered``."""
    from perception.metrics import GroundTruth, yolo_truths
    out: Dict[str, list] = {"ven": [], "fsc": []}
    folder = Path(cfg.val_data)
    if (folder / "images").is_dir():
        for p in sorted((folder / "images").glob("*.jpg")):
            src = p.stem.split("_")[0]
            if src not in out or (cfg.val_limit and len(out[src]) >= cfg.val_limit):
                continue
            bgr = cv2.imread(str(p), cv2.IMREAD_COLOR)
            lab = folder / "labels" / (p.stem + ".txt")
            lines = lab.read_text().splitlines() if lab.is_file() else []
            out[src].append((bgr, yolo_truths(lines, bgr.shape[1], bgr.shape[0])))
    names = ("red", "orange", "yellow", "blue", "green")
    out["rendered"] = []
    for i in range(cfg.heldout_frames):
        f = make_frame(HELDOUT_SEED0 + i, kind="oakd")
        truths = [GroundTruth(tuple(float(v) for v in b), names[int(c)]) for b, c in zip(f.boxes, f.classes)]
        truths += [GroundTruth(tuple(float(v) for v in b), None) for b in f.ignore]
        out["rendered"].append((f.bgr, truths))
    return {k: v for k, v in out.items() if v}


def evaluate(detect: Callable[[np.ndarray], list], sets: Dict[str, list], operating_score: float = 0.3
             ) -> Dict[str, dict]:
    """perception.metrics summaries per set; ``detect`` should return candidates down to a low
    score (AP ranks them), recall/precision/colour count those >= ``operating_score``."""
    from perception.metrics import DetectionScore
    res = {}
    for name, frames in sets.items():
        score = DetectionScore(operating_score=operating_score)
        for bgr, truths in frames:
            score.add(detect(bgr), truths)
        res[name] = score.summary()
    return res


def _giou(pred_off, pred_log_size, true_off, true_log_size):
    """Generalised IoU (Rezatofighi et al. 2019) of boxes given as centre offset and log size in
    cells, relative to the same cell; all (N, 2, S, S), result (N, 1, S, S)."""
    import torch
    ps = torch.exp(pred_log_size.clamp(-4.0, 6.0))
    ts = torch.exp(true_log_size)
    p1, p2 = pred_off - ps / 2, pred_off + ps / 2
    t1, t2 = true_off - ts / 2, true_off + ts / 2
    inter = (torch.minimum(p2, t2) - torch.maximum(p1, t1)).clamp(min=0).prod(dim=1, keepdim=True)
    union = ps.prod(dim=1, keepdim=True) + ts.prod(dim=1, keepdim=True) - inter
    hull = (torch.maximum(p2, t2) - torch.minimum(p1, t1)).prod(dim=1, keepdim=True)
    return inter / union - (hull - union) / hull


def _loss(out, heat, weight, colour, reg, reg_mask, iou_weight: float = 0.0):
    """Training loss and its parts (heat, colour, offset, size, giou): focal heatmap loss
    (CenterNet), colour cross-entropy, L1 offset and log size, and with ``iou_weight`` a GIoU
    box loss at the centre cells."""
    import torch
    import torch.nn.functional as F
    p = torch.sigmoid(out[:, 0:1]).clamp(1e-4, 1 - 1e-4)
    pos = (heat >= 1.0).float()
    n_pos = pos.sum().clamp(min=1.0)
    focal = -(torch.log(p) * (1 - p) ** 2 * pos + torch.log(1 - p) * p ** 2 * (1 - heat) ** 4 * (1 - pos))
    l_heat = (focal * weight).sum() / n_pos
    l_col = F.cross_entropy(out[:, 1:6], colour, ignore_index=-1) if (colour >= 0).any() else out.sum() * 0
    m = reg_mask[:, None]
    off = torch.sigmoid(out[:, 6:8])
    l_off = (torch.abs(off - reg[:, 0:2]) * m).sum() / n_pos
    l_size = (torch.abs(out[:, 8:10] - reg[:, 2:4]) * m).sum() / n_pos
    total = l_heat + l_col + l_off + 0.5 * l_size
    l_giou = out.sum() * 0
    if iou_weight > 0.0:
        giou = _giou(off, out[:, 8:10], reg[:, 0:2], reg[:, 2:4])
        l_giou = ((1.0 - giou) * m).sum() / n_pos
        total = total + iou_weight * l_giou
    return total, tuple(float(v.detach()) for v in (l_heat, l_col, l_off, l_size, l_giou))


def _batch(cfg: TrainConfig, real, synth, picks, key):
    """Input tensor (N, 3, crop, crop) and target tensors of the picked items; sample k of the
    batch is augmented with the Generator seeded by ``(*key, k)``."""
    import torch
    xs, hs, ws, cs, rs, ms = [], [], [], [], [], []
    for k, (src, i) in enumerate(picks):
        item = real[i] if src == "r" else _decode_item(synth[i])
        img, boxes, classes, ignore = D.augment(np.random.default_rng([*key, k]), item, cfg.crop)
        h, w_, c, r, m = D.targets(boxes, classes, ignore, cfg.crop)
        xs.append(cv2.cvtColor(img, cv2.COLOR_BGR2RGB).transpose(2, 0, 1))
        hs.append(h), ws.append(w_), cs.append(c), rs.append(r), ms.append(m)
    x = torch.from_numpy(np.stack(xs).astype(np.float32) / 255.0)
    return x, [torch.from_numpy(np.stack(a)) for a in (hs, ws, cs, rs, ms)]


def _picks(rng, cfg: TrainConfig, n_real_items: int, n_synth_items: int, n: int):
    """n (source, index) pairs, ``real_fraction`` of them real, in a random order."""
    n_real = int(round(n * cfg.real_fraction)) if n_synth_items else n
    picks = [("r", int(i)) for i in rng.integers(0, n_real_items, n_real)]
    if n_synth_items:
        picks += [("s", int(i)) for i in rng.integers(0, n_synth_items, n - n_real)]
    return [picks[i] for i in rng.permutation(len(picks))]


EMA_RAMP_STEPS = 1000.0    # the average's decay ramps up as decay * (1 - exp(-updates / this))


def _ema(model, decay: float):
    """The model's exponential moving average (weights and BatchNorm buffers; torch's
    AveragedModel), or None for ``decay`` 0. The decay ramps up with the updates, as in
    YOLOv5's ModelEMA, so the random initial weights leave the average within the first
    epochs. The average is what is validated and shipped: single late steps move it little,
    so the numbers do not jump between epochs."""
    if not decay:
        return None
    from torch.optim.swa_utils import AveragedModel

    def ema_avg(averaged, current, num_averaged):
        d = float(decay) * (1.0 - math.exp(-float(num_averaged) / EMA_RAMP_STEPS))
        return averaged * d + current * (1.0 - d)
    return AveragedModel(model, avg_fn=ema_avg, use_buffers=True)


def precise_bn(model, cfg: TrainConfig, real, synth) -> None:
    """Recompute the BatchNorm statistics as plain averages over ``cfg.bn_batches`` fresh
    training batches, weights unchanged ("precise BN": Wu and Johnson, Rethinking "Batch" in
    BatchNorm, 2021): the running averages of the last steps follow the last few batches'
    mix of real and rendered crops, which made the validation numbers jump between epochs."""
    import torch
    bns = [m for m in model.modules() if isinstance(m, torch.nn.BatchNorm2d)]
    saved = [m.momentum for m in bns]
    for m in bns:
        m.reset_running_stats()
        m.momentum = None                      # cumulative average
    model.train()
    rng = np.random.default_rng([cfg.seed, 0x626E])
    bar = Progress(cfg.bn_batches, "precise BN", cfg.progress)
    with torch.no_grad():
        for b in range(cfg.bn_batches):
            x, _ = _batch(cfg, real, synth, _picks(rng, cfg, len(real), len(synth), cfg.batch), (cfg.seed, 0x626E, b))
            model(x)
            bar.update(b + 1)
    for m, mom in zip(bns, saved):
        m.momentum = mom
    model.eval()


def torch_detect_fn(model, conf: float = 0.3):
    """detect(bgr) through the torch model with the runtime's own pre/post-processing."""
    import torch

    from perception.detectors.learned import decode, prepare

    def detect(bgr):
        blob, pad = prepare(bgr)
        with torch.no_grad():
            out = model(torch.from_numpy(blob)).numpy()
        return decode(out, pad, conf)
    return detect


def _curve_png(history: List[dict], path: Path) -> None:
    """Loss and validation AP50 per epoch, drawn with OpenCV (no plotting dependency)."""
    W, H, m = 720, 360, 50
    img = np.full((H, W, 3), 255, np.uint8)
    n = len(history)
    if n == 0:
        cv2.imwrite(str(path), img)
        return
    xs = lambda i: int(m + (W - 2 * m) * (i / max(n - 1, 1)))  # noqa: E731
    cv2.rectangle(img, (m, m), (W - m, H - m), (0, 0, 0), 1)
    losses = [h["loss"] for h in history]
    lmax = max(losses) * 1.05
    series = [("loss (left axis, 0..%.2f)" % lmax, [v / lmax for v in losses], (0, 0, 0))]
    palette = {"ven": (200, 80, 20), "fsc": (0, 140, 255), "rendered": (40, 160, 40)}
    for name, col in palette.items():
        vals = [h.get("val", {}).get(name, {}).get("ap50") for h in history]
        if any(v is not None for v in vals):
            series.append((f"AP50 {name} (0..1)", [v if v is not None and not math.isnan(v) else None for v in vals], col))
    for k, (label, vals, col) in enumerate(series):
        pts = [(xs(i), int(H - m - (H - 2 * m) * v)) for i, v in enumerate(vals) if v is not None]
        for a, b in zip(pts, pts[1:]):
            cv2.line(img, a, b, col, 2, cv2.LINE_AA)
        for p in pts:
            cv2.circle(img, p, 3, col, -1)
        cv2.putText(img, label, (m + 10, m + 18 + 18 * k), cv2.FONT_HERSHEY_SIMPLEX, 0.5, col, 1, cv2.LINE_AA)
    cv2.putText(img, f"epoch 1..{n}", (W // 2 - 40, H - 15), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.imwrite(str(path), img)


def export_onnx(model, path: Path, opset: int = 13) -> None:
    """The ExportModel of ``model`` as ONNX (torch's TorchScript-based exporter, opset 13).

    Exported at a fixed 1 x 3 x 416 x 416: OpenCV's DNN reshapes the fully convolutional net
    to any input that is a multiple of 32 (checked with OpenCV 4.10 and 5.1), whereas
    OpenCV 4.10 cannot import the graph exported with dynamic height and width axes.
    """
    import torch

    from mission.detector_training.model import ExportModel
    exp = ExportModel(model).eval()
    x = torch.zeros(1, 3, 416, 416)
    torch.onnx.export(exp, (x,), str(path), opset_version=opset, dynamo=False, input_names=["images"],
                      output_names=["out"])


def onnx_agreement(onnx_path: Path, model, frames: Sequence[np.ndarray]) -> dict:
    """Max |torch - OpenCV DNN| of the raw outputs, and of the decoded boxes, on frames."""
    import torch

    from perception.detectors.learned import LearnedDetector, decode, prepare
    det = LearnedDetector(onnx_path)
    exp = __import__("mission.detector_training.model", fromlist=["ExportModel"]).ExportModel(model).eval()
    raw, box = 0.0, 0.0
    n_diff = 0
    for bgr in frames:
        blob, pad = prepare(bgr)
        with torch.no_grad():
            t = exp(torch.from_numpy(blob)).numpy()
        o, _ = det.forward(bgr)
        raw = max(raw, float(np.abs(t - o).max()))
        a, b = decode(t, pad), decode(o, pad)
        if len(a) != len(b) or any(x.colour != y.colour for x, y in zip(a, b)):
            n_diff += 1
            continue
        for x, y in zip(a, b):
            box = max(box, float(np.abs(np.subtract(x.bbox, y.bbox)).max()))
    return {"max_abs_output": raw, "max_abs_box_px": box, "frames_with_different_detections": n_diff,
            "frames": len(frames)}


def train(cfg: TrainConfig, log: Callable[[str], None] = print) -> dict:
    import torch

    from mission.detector_training.model import ConeNet, ExportModel
    if not 0 <= cfg.seed * 100_000 + cfg.synth_frames <= HELDOUT_SEED0:
        raise ValueError(f"seed {cfg.seed}: training frames would reach the held-out seeds (use 0..9999)")
    t_start = time.perf_counter()
    torch.manual_seed(cfg.seed)
    torch.use_deterministic_algorithms(True)
    torch.set_num_threads(max(1, int(cfg.threads)))
    cv2.setNumThreads(1)
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)

    real = D.load_yolo_folder(Path(cfg.train_data), hue_shift=tuple(cfg.real_hue_shift), scale=(0.12, 1.1),
                              limit=cfg.real_limit, recolour=cfg.real_recolour)
    if not real:
        raise ValueError(f"{cfg.train_data}: no training images (expected images/*.jpg and labels/*.txt)")
    synth = _synth_items(cfg) if cfg.synth_frames > 0 else []
    sets = validation_sets(cfg)
    log(f"data: {len(real)} real training images ({sum(len(i.boxes) for i in real)} boxes), "
        f"{len(synth)} synthetic frames ({sum(len(i.boxes) for i in synth)} boxes); validation: "
        + ", ".join(f"{k} {len(v)}" for k, v in sets.items()))

    model = ConeNet(cfg.width, cfg.box_head)
    n_params = sum(p.numel() for p in model.parameters())
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=1e-4)
    steps_per_epoch = max(1, cfg.samples_per_epoch // cfg.batch)
    total_steps = steps_per_epoch * cfg.epochs
    warm = min(100, total_steps // 10 + 1)
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda s: min(1.0, (s + 1) / warm) * 0.5 * (1 + math.cos(math.pi * min(s, total_steps) / total_steps)))
    ema = _ema(model, cfg.ema_decay)
    shipped = ema.module if ema is not None else model
    history: List[dict] = []
    with ThreadPoolExecutor(max_workers=1) as prefetch:     # the next batch is augmented during this step
        for epoch in range(cfg.epochs):
            model.train()
            picks = _picks(np.random.default_rng([cfg.seed, epoch]), cfg, len(real), len(synth), cfg.samples_per_epoch)
            bar = Progress(steps_per_epoch, f"epoch {epoch + 1}/{cfg.epochs}", cfg.progress)
            losses, parts = [], []

            def batch_of(step: int, epoch: int = epoch, picks=picks):
                return _batch(cfg, real, synth, picks[step * cfg.batch:(step + 1) * cfg.batch], (cfg.seed, epoch, step))
            pending = prefetch.submit(batch_of, 0)
            for step in range(steps_per_epoch):
                x, tgt = pending.result()
                if step + 1 < steps_per_epoch:
                    pending = prefetch.submit(batch_of, step + 1)
                loss, part = _loss(model(x), *tgt, iou_weight=cfg.box_iou_weight)
                opt.zero_grad()
                loss.backward()
                opt.step()
                sched.step()
                if ema is not None:
                    ema.update_parameters(model)
                losses.append(float(loss.detach()))
                parts.append(part)
                bar.update(step + 1, f"loss {np.mean(losses[-20:]):.3f}")
            rec = {"epoch": epoch + 1, "loss": float(np.mean(losses)),
                   "loss_parts": dict(zip(("heat", "colour", "offset", "size", "giou"), np.mean(parts, axis=0).round(4).tolist())),
                   "lr": float(sched.get_last_lr()[0]), "wall_s": round(time.perf_counter() - t_start, 1)}
            if (epoch + 1) % cfg.val_every == 0 or epoch + 1 == cfg.epochs:
                shipped.eval()
                rec["val"] = evaluate(torch_detect_fn(ExportModel(shipped).eval(), conf=0.05), sets, operating_score=0.3)
                log(f"epoch {epoch + 1}: loss {rec['loss']:.3f}; " + "; ".join(
                    f"{k} AP50 {v['ap50']:.3f} R {v['recall']:.2f} P {v['precision']:.2f} colour {v['colour_accuracy']:.3f}"
                    for k, v in rec["val"].items()))
            history.append(rec)
            (out / "metrics.json").write_text(json.dumps(history, indent=1))
            _curve_png(history, out / "training_curve.png")

    return finish(cfg, model, real, synth, sets, history, t_start, log)


def finish(cfg: TrainConfig, model, real, synth, sets, history: List[dict], t_start: float,
           log: Callable[[str], None] = print) -> dict:
    """After the last epoch: precise BN, a last validation, weights, ONNX, agreement, summary."""
    import torch

    from mission.detector_training.model import ExportModel
    out = Path(cfg.out)
    if cfg.bn_batches > 0:
        precise_bn(model, cfg, real, synth)
        rec = {"epoch": cfg.epochs, "stage": "precise-bn", "wall_s": round(time.perf_counter() - t_start, 1),
               "val": evaluate(torch_detect_fn(ExportModel(model).eval(), conf=0.05), sets, operating_score=0.3)}
        log("after precise BN: " + "; ".join(
            f"{k} AP50 {v['ap50']:.3f} R {v['recall']:.2f} P {v['precision']:.2f} colour {v['colour_accuracy']:.3f}"
            for k, v in rec["val"].items()))
        history.append(rec)
        (out / "metrics.json").write_text(json.dumps(history, indent=1))
    model.eval()
    torch.save(model.state_dict(), out / "cone_detector.pt")
    export_onnx(model, out / "cone_detector.onnx")
    probe = [f[0] for f in sets.get("rendered", [])[:10]] + [f[0] for f in sets.get("ven", [])[:3]] \
        + [f[0] for f in sets.get("fsc", [])[:3]]
    agree = onnx_agreement(out / "cone_detector.onnx", model, probe)
    summary = {"config": asdict(cfg), "parameters": int(sum(p.numel() for p in model.parameters())),
               "onnx_bytes": (out / "cone_detector.onnx").stat().st_size,
               "data": {"real_images": len(real), "real_boxes": int(sum(len(i.boxes) for i in real)),
                        "synthetic_frames": len(synth), "synthetic_boxes": int(sum(len(i.boxes) for i in synth))},
               "versions": {"python": platform.python_version(), "torch": torch.__version__,
                            "opencv": cv2.__version__, "numpy": np.__version__},
               "wall_time_s": round(time.perf_counter() - t_start, 1), "final": history[-1] if history else None,
               "onnx_agreement": agree, "onnx_opset": 13}
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    log(f"done in {summary['wall_time_s']:.0f} s: {out / 'cone_detector.onnx'} ({summary['onnx_bytes']} bytes); "
        f"torch vs OpenCV: max |output| diff {agree['max_abs_output']:.2e}, boxes {agree['max_abs_box_px']:.2e} px")
    return summary


def finish_from(cfg: TrainConfig, weights: str, log: Callable[[str], None] = print) -> dict:
    """:func:`finish` for the weights a run's last epoch saved (a run stopped before its final
    stage, or trained by an earlier version without it): the same data and seeds as
    :func:`train`, the run's ``metrics.json`` in ``cfg.out`` kept and extended."""
    import torch

    from mission.detector_training.model import ConeNet
    t_start = time.perf_counter()
    torch.manual_seed(cfg.seed)
    torch.use_deterministic_algorithms(True)
    torch.set_num_threads(max(1, int(cfg.threads)))
    cv2.setNumThreads(1)
    model = ConeNet.from_state_dict(torch.load(weights, map_location="cpu", weights_only=True))
    real = D.load_yolo_folder(Path(cfg.train_data), hue_shift=tuple(cfg.real_hue_shift), scale=(0.12, 1.1),
                              limit=cfg.real_limit, recolour=cfg.real_recolour)
    synth = _synth_items(cfg) if cfg.synth_frames > 0 else []
    sets = validation_sets(cfg)
    path = Path(cfg.out) / "metrics.json"
    history = [h for h in json.loads(path.read_text()) if h.get("stage") != "precise-bn"] if path.is_file() else []
    return finish(cfg, model, real, synth, sets, history, t_start, log)


__all__ = ["TrainConfig", "train", "finish", "finish_from", "precise_bn", "export_onnx", "onnx_agreement", "evaluate", "validation_sets",
           "torch_detect_fn", "HELDOUT_SEED0"]
