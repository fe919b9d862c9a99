"""Training of the mask refiner (:mod:`refine`) on a frozen exported model.

    cd model
    /usr/bin/python3 -m cranepick_model.train_refine cache --weights weights/default --data DIR --out RUN
    /usr/bin/python3 -m cranepick_model.train_refine train --data DIR --out RUN [--iterations N] [--resume]
    /usr/bin/python3 -m cranepick_model.train_refine train-fg --refiner R/refiner.pt --data DIR --out RUN [--resume]

``cache`` runs the exported model (OpenCV DNN, the runtime's path) over the training split once and
keeps, per scene, what the refiner sees at run time: the instance head's coarse logits of every mask,
the grasps they belong to (camera pixels) and the trunk's segmentation features (``RUN/cache/NNNNN.npz``,
float16). It skips scenes already cached, so an interrupted run resumes. ``train`` then fits the refiner
on those masks against the ground-truth instance under each grasp centre: binary cross-entropy over
up to ``--points`` pixels of each mask's band, Adam with a cosine schedule, a checkpoint every 100
iterations (``RUN/refiner-checkpoint.pt``, resumable) and ``RUN/refiner.pt`` at the end.
``train-fg`` fits the foreground head (refine.py) on a trained refiner's frozen maps against the
ground-truth foreground at the points whose coarse foreground logit is near zero: ``RUN/refiner-fg.pt``
(the refiner as it was, plus the head), checkpoints in ``RUN/refiner-fg-checkpoint.pt``.
"""

from __future__ import annotations

import argparse
import glob
import json
import math
import os
import sys
import time
from typing import NamedTuple

import numpy as np
import torch
import torch.nn.functional as F

from . import refine, runtime
from .data import grasp_object_ids
from .progress import Progress
from .train import open_dataset


CACHE_KEYS = ("logits", "grasps", "ids", "seg", "fg")


def cached(path: str) -> bool:
    """Whether a scene's cache file holds everything the trainings read (caches written before the
    foreground head lack ``fg``: those scenes are cached again)."""
    if not os.path.exists(path):
        return False
    with np.load(path) as c:
        return all(k in c.files for k in CACHE_KEYS)


def cache(weights: str, data_root: str, split: str, out: str, limit: int | None, progress: bool) -> int:
    manifest = runtime.load_manifest(weights)
    # the coarse outputs are what it keeps: a refiner the folder ships would only cost time here
    pipeline = runtime.Pipeline(manifest, runtime.OpenCVEngine(weights, manifest))
    pipeline.refiner = None
    dataset = open_dataset(data_root, split)
    folder = os.path.join(out, "cache")
    os.makedirs(folder, exist_ok=True)
    n = min(len(dataset), limit) if limit else len(dataset)
    todo = [i for i in range(n) if not cached(os.path.join(folder, f"{i:05d}.npz"))]
    bar = Progress(n, label="cache", unit="scene", initial=n - len(todo)) if progress else None
    for i in todo:
        item = dataset[i]
        res = pipeline(item["rgb"], item["depth"], keep_logits=True)
        grasps = res["grasps"][:len(res["mask_logits"])]
        ids = grasp_object_ids(grasps, item["instances"])
        tmp = os.path.join(folder, f"{i:05d}.tmp.npz")
        np.savez(tmp, logits=res["mask_logits"].astype(np.float16), grasps=grasps.astype(np.float32),
                 ids=ids.astype(np.int32), seg=res["seg_features"].astype(np.float16),
                 fg=res["fg_logits"].astype(np.float16))
        os.replace(tmp, os.path.join(folder, f"{i:05d}.npz"))
        if bar:
            bar.update()
    if bar:
        bar.close()
    with open(os.path.join(out, "cache.json"), "w", encoding="utf-8") as f:
        json.dump({"weights_manifest": manifest.get("name"), "split": split, "scenes": n,
                   "input": manifest["input"]}, f, indent=1)
    return 0


class CachedScene(NamedTuple):
    """One cached scene as the trainings read it: the dataset item, the refiner's image and depth
    inputs, the trunk's seg features, the coarse mask logits with their grasps and object ids, and
    the coarse foreground logits (None in a cache written before the foreground head)."""
    item: dict
    image: np.ndarray
    depth: np.ndarray
    seg: np.ndarray
    logits: np.ndarray
    grasps: np.ndarray
    ids: np.ndarray
    fg: np.ndarray | None


def frame_maps(refiner, scenes: list[CachedScene]):
    """The refiner's fine and context maps of a batch of scenes."""
    return refiner.features(torch.from_numpy(np.stack([sc.image for sc in scenes])),
                            torch.from_numpy(np.stack([sc.depth for sc in scenes])),
                            torch.from_numpy(np.stack([sc.seg for sc in scenes])))


def cache_meta(out: str) -> dict:
    """RUN/cache.json; FileNotFoundError naming it where there is no cache."""
    path = os.path.join(out, "cache.json")
    if not os.path.isfile(path):
        raise FileNotFoundError(f"{path}: no cache (run `train_refine cache` first)")
    with open(path, encoding="utf-8") as f:
        return json.load(f)


def set_cosine_lr(opt, lr: float, it: int, iterations: int) -> None:
    for g in opt.param_groups:
        g["lr"] = lr * 0.5 * (1 + math.cos(math.pi * it / iterations))


class Batches:
    """Scenes of the cache with the dataset items they came from, as the refiner's training inputs."""

    def __init__(self, data_root: str, split: str, out: str, cfg: dict, manifest_input: dict):
        self.dataset = open_dataset(data_root, split)
        # NNNNN.npz, not the NNNNN.tmp.npz of a write that was cut off
        self.files = sorted(glob.glob(os.path.join(out, "cache", "[0-9][0-9][0-9][0-9][0-9].npz")))
        if not self.files:
            raise FileNotFoundError(f"{out}/cache: no cached scenes (run `train_refine cache` first)")
        self.cfg = cfg
        self.input = manifest_input

    def scene(self, k: int):
        path = self.files[k]
        index = int(os.path.basename(path).split(".")[0])
        c = np.load(path)
        item = self.dataset[index]
        if self.cfg["fine_input"] == "camera":
            blob, depth_in = runtime.refine_camera_input(self.input, item["rgb"], item["depth"])
        else:
            blob, depth_in = runtime.network_input(self.input, item["rgb"], item["depth"])
        image = blob[0]
        d = refine.depth_channels(depth_in, self.cfg["depth_min_m"], self.cfg["depth_max_m"])
        fg = c["fg"].astype(np.float32) if "fg" in c.files else None
        return CachedScene(item, image, d, c["seg"][0].astype(np.float32), c["logits"].astype(np.float32),
                           c["grasps"], c["ids"], fg)

    def sample(self, rng, batch: int) -> list["CachedScene"]:
        """``batch`` scenes drawn without replacement."""
        return [self.scene(int(k)) for k in rng.choice(len(self.files), batch, replace=False)]


def log_window(log, iteration: int, loss, window: np.ndarray, t0: float) -> None:
    """One line of the training log: the last window's points (right before, right after, total),
    which it then empties."""
    rec = {"iteration": iteration, "loss": float(loss), "point_acc_coarse": window[0] / window[2],
           "point_acc_refined": window[1] / window[2], "seconds": time.time() - t0}
    log.write(json.dumps(rec) + "\n")
    log.flush()
    window[:] = 0


def save_checkpoint(path: str, state: dict) -> None:
    """``state`` into ``path``, written whole before it replaces the old one."""
    tmp = path + ".tmp"
    torch.save(state, tmp)
    os.replace(tmp, path)


def masks_loss(refiner, fine, context, item, logits, grasps, ids, rng, masks_per_scene: int, points: int):
    """Summed loss over up to ``masks_per_scene`` masks of one scene, the mask count and the points'
    (correct before, correct after, total)."""
    size = item["rgb"].shape[:2]
    chosen = np.flatnonzero(ids > 0)
    rng.shuffle(chosen)
    total, count, stats = torch.zeros(()), 0, np.zeros(3)
    for m in chosen[:masks_per_scene]:
        coarse = refine.coarse_at_camera(logits[m], size)
        rows, cols = refine.band_points(coarse, refiner.cfg["band_px"])
        if len(rows) == 0:
            continue
        if len(rows) > points:
            pick = rng.choice(len(rows), points, replace=False)
            rows, cols = rows[pick], cols[pick]
        target = torch.from_numpy((item["instances"][rows, cols] == ids[m]).astype(np.float32))
        raw = refine.raw_point_features(item["rgb"], item["depth"], rows, cols, grasps[m], refiner.cfg)
        xy = refine.normalised_xy(cols, rows, size)
        centre = refine.normalised_xy([float(grasps[m][0])], [float(grasps[m][1])], size)[0]
        out = refine.refine_logits(refiner, fine, context, coarse[rows, cols], raw, xy, centre)
        total = total + F.binary_cross_entropy_with_logits(out, target)
        count += 1
        with torch.no_grad():
            stats += [((torch.from_numpy(coarse[rows, cols]) > 0).float() == target).sum().item(),
                      ((out > 0).float() == target).sum().item(), len(rows)]
    return total, count, stats


def train(data_root: str, split: str, out: str, iterations: int, batch: int, points: int, lr: float,
          resume: bool, seed: int, progress: bool, fine_input: str = "network") -> int:
    meta = cache_meta(out)
    refiner = refine.Refiner({"fine_input": fine_input})
    opt = torch.optim.Adam(refiner.parameters(), lr=lr)
    start = 0
    ckpt_path = os.path.join(out, "refiner-checkpoint.pt")
    if resume and os.path.isfile(ckpt_path):
        state = torch.load(ckpt_path, map_location="cpu")
        trained = state.get("cfg", refine.DEFAULTS)["fine_input"]  # checkpoints before the key: network
        if trained != fine_input:
            raise ValueError(f"{ckpt_path}: trained with fine_input {trained!r}, not {fine_input!r}: resume with "
                             "the same --fine-input, or another --out")
        refiner.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        start = state["iteration"]
        print(f"train_refine: resumed at iteration {start}", flush=True)
    batches = Batches(data_root, split, out, refiner.cfg, meta["input"])
    log = open(os.path.join(out, "refine-log.jsonl"), "a", encoding="utf-8")
    bar = Progress(iterations, label="train_refine", unit="it", initial=start) if progress else None
    refiner.train()
    window = np.zeros(3)
    t0 = time.time()
    for it in range(start, iterations):
        rng = np.random.default_rng(seed * 1_000_003 + it)
        set_cosine_lr(opt, lr, it, iterations)
        scenes = batches.sample(rng, batch)
        fine, context = frame_maps(refiner, scenes)
        loss, count = torch.zeros(()), 0
        for b, sc in enumerate(scenes):
            l, c, st = masks_loss(refiner, fine[b], context[b], sc.item, sc.logits, sc.grasps, sc.ids, rng, 6, points)
            loss, count, window = loss + l, count + c, window + st
        if count == 0:
            continue
        loss = loss / count
        opt.zero_grad()
        loss.backward()
        opt.step()
        if (it + 1) % 20 == 0:
            log_window(log, it + 1, loss, window, t0)
        if (it + 1) % 100 == 0 or it + 1 == iterations:
            save_checkpoint(ckpt_path, {"model": refiner.state_dict(), "optimizer": opt.state_dict(),
                                        "iteration": it + 1, "cfg": refiner.cfg})
        if bar:
            bar.update(loss=f"{float(loss):.4f}")
    if bar:
        bar.close()
    refine.save(refiner, os.path.join(out, "refiner.pt"), iterations=iterations, split=split)
    print(f"train_refine: wrote {os.path.join(out, 'refiner.pt')}", flush=True)
    return 0


def foreground_loss(refiner, fine, context, item, fg, rng, points: int):
    """Loss of the foreground head over up to ``points`` of one scene's points (refine.fg_points) and
    the points' (correct before, correct after, total); None where the scene has none."""
    size = item["rgb"].shape[:2]
    coarse = refine.coarse_at_camera(fg, size)
    rows, cols = refine.fg_points(coarse, refiner.cfg["fg_max_abs_logit"])
    if len(rows) == 0:
        return None, np.zeros(3)
    if len(rows) > points:
        pick = rng.choice(len(rows), points, replace=False)
        rows, cols = rows[pick], cols[pick]
    target = torch.from_numpy((item["instances"][rows, cols] > 0).astype(np.float32))
    raw = refine.fg_raw_point_features(item["rgb"], item["depth"], rows, cols, refiner.cfg)
    x = refine.fg_point_features(fine, context, coarse[rows, cols], raw, refine.normalised_xy(cols, rows, size))
    out = x[:, 0] + refiner.fg_head(x.t()[None, :, :, None])[0, 0, :, 0]
    with torch.no_grad():
        stats = [((x[:, 0] > 0).float() == target).sum().item(), ((out > 0).float() == target).sum().item(),
                 len(rows)]
    return F.binary_cross_entropy_with_logits(out, target), np.asarray(stats, float)


def file_digest(path: str) -> str:
    import hashlib

    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def train_foreground(data_root: str, split: str, out: str, base: str, iterations: int, batch: int, points: int,
                     lr: float, resume: bool, seed: int, progress: bool, head: dict | None = None) -> int:
    """The foreground head on the frozen maps of the refiner ``base`` (its features and instance head
    are kept as they are): ``OUT/refiner-fg.pt``, checkpoints in ``OUT/refiner-fg-checkpoint.pt``."""
    meta = cache_meta(out)
    trained = refine.load(base)
    if trained.cfg["foreground"]:
        raise ValueError(f"{base}: already has a foreground head; give the refiner it was trained on")
    refiner = refine.Refiner(dict(trained.cfg, foreground=True, **(head or {})))
    missing = refiner.load_state_dict(trained.state_dict(), strict=False).missing_keys
    assert all(k.startswith("fg_head.") for k in missing), missing
    for name, param in refiner.named_parameters():
        param.requires_grad_(name.startswith("fg_head."))
    opt = torch.optim.Adam(refiner.fg_head.parameters(), lr=lr)
    digest = file_digest(base)
    start = 0
    ckpt_path = os.path.join(out, "refiner-fg-checkpoint.pt")
    if resume and os.path.isfile(ckpt_path):
        state = torch.load(ckpt_path, map_location="cpu")
        kept = {k: state.get("cfg", {}).get(k) for k in (head or {})}
        if kept != (head or {}):
            raise ValueError(f"{ckpt_path}: its head has {kept}, not {head}: resume with the same settings, or "
                             "another --out")
        if state.get("base_sha256") != digest:
            raise ValueError(f"{ckpt_path}: trained on another refiner than {base}: resume with the same "
                             "--refiner, or another --out")
        refiner.fg_head.load_state_dict(state["fg_head"])
        opt.load_state_dict(state["optimizer"])
        start = state["iteration"]
        print(f"train_refine: resumed the foreground head at iteration {start}", flush=True)
    batches = Batches(data_root, split, out, refiner.cfg, meta["input"])
    log = open(os.path.join(out, "refine-fg-log.jsonl"), "a", encoding="utf-8")
    bar = Progress(iterations, label="train_refine fg", unit="it", initial=start) if progress else None
    refiner.eval()  # no dropout or normalisation in it: eval only keeps the frozen parts as they are
    window = np.zeros(3)
    t0 = time.time()
    for it in range(start, iterations):
        rng = np.random.default_rng(seed * 1_000_003 + it)
        set_cosine_lr(opt, lr, it, iterations)
        scenes = batches.sample(rng, batch)
        if any(sc.fg is None for sc in scenes):
            raise ValueError(f"{out}/cache: scenes without coarse foreground logits (cached before the "
                             "foreground head): run `train_refine cache` again, it fills them in")
        with torch.no_grad():
            fine, context = frame_maps(refiner, scenes)
        losses = []
        for b, sc in enumerate(scenes):
            loss, st = foreground_loss(refiner, fine[b], context[b], sc.item, sc.fg, rng, points)
            window += st
            if loss is not None:
                losses.append(loss)
        if not losses:
            continue
        loss = torch.stack(losses).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        if (it + 1) % 20 == 0:
            log_window(log, it + 1, loss, window, t0)
        if (it + 1) % 100 == 0 or it + 1 == iterations:
            save_checkpoint(ckpt_path, {"fg_head": refiner.fg_head.state_dict(), "optimizer": opt.state_dict(),
                                        "iteration": it + 1, "base_sha256": digest, "cfg": refiner.cfg})
        if bar:
            bar.update(loss=f"{float(loss):.4f}")
    if bar:
        bar.close()
    path = os.path.join(out, "refiner-fg.pt")
    # what the base was trained with (its iterations, split) stays with it; the head's own beside
    extras = {k: v for k, v in torch.load(base, map_location="cpu").items() if k not in ("cfg", "model")}
    refine.save(refiner, path, **dict(extras, fg_iterations=iterations, fg_split=split, base_sha256=digest))
    print(f"train_refine: wrote {path}", flush=True)
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python3 -m cranepick_model.train_refine", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    c = sub.add_parser("cache", help="run the frozen model over the training split and keep its coarse masks")
    c.add_argument("--weights", required=True)
    t = sub.add_parser("train", help="fit the refiner on the cache")
    t.add_argument("--iterations", type=int, default=3000)
    t.add_argument("--batch", type=int, default=4)
    t.add_argument("--points", type=int, default=1536)
    t.add_argument("--lr", type=float, default=1e-3)
    t.add_argument("--seed", type=int, default=1)
    t.add_argument("--resume", action="store_true")
    t.add_argument("--fine-input", choices=refine.FINE_INPUTS, default="network",
                   help="the refiner's fine map from the network's input (shipped) or the camera image "
                        "(an experiment the C++ runtime does not run; refine.py)")
    fg = sub.add_parser("train-fg", help="fit the foreground head on the frozen maps of a trained refiner")
    fg.add_argument("--refiner", required=True, help="the refiner.pt whose maps it reads (kept as it is)")
    fg.add_argument("--iterations", type=int, default=3000)
    fg.add_argument("--batch", type=int, default=4)
    fg.add_argument("--points", type=int, default=4096)
    fg.add_argument("--lr", type=float, default=1e-3)
    fg.add_argument("--seed", type=int, default=1)
    fg.add_argument("--resume", action="store_true")
    fg.add_argument("--hidden", type=int, default=refine.DEFAULTS["fg_hidden"], help="the head's width")
    fg.add_argument("--patch-px", type=int, default=refine.DEFAULTS["fg_patch_px"],
                    help="raw features of the 3x3 pixels this far apart about each point (0: the point only)")
    for p in (c, t, fg):
        p.add_argument("--data", required=True)
        p.add_argument("--split", default="training_0")
        p.add_argument("--out", required=True)
        p.add_argument("--threads", type=int, default=1)
        p.add_argument("--no-progress", action="store_true")
    c.add_argument("--limit", type=int)
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    import cv2

    cv2.setNumThreads(args.threads)
    os.makedirs(args.out, exist_ok=True)
    try:
        if args.command == "cache":
            return cache(args.weights, args.data, args.split, args.out, args.limit, not args.no_progress)
        if args.command == "train-fg":
            return train_foreground(args.data, args.split, args.out, args.refiner, args.iterations, args.batch,
                                    args.points, args.lr, args.resume, args.seed, not args.no_progress,
                                    {"fg_hidden": args.hidden, "fg_patch_px": args.patch_px})
        return train(args.data, args.split, args.out, args.iterations, args.batch, args.points, args.lr,
                     args.resume, args.seed, not args.no_progress, args.fine_input)
    except (FileNotFoundError, ValueError) as e:
        print(f"train_refine: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
