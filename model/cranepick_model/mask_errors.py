"""Where the instance IoU goes: every wrong pixel of a predicted mask, put in one place.

For a predicted mask P and its object's true mask G, the lost IoU is exactly the wrong pixels over
the union, ``1 - |P & G| / |P | G| = |P ^ G| / |P | G|``, so each wrong pixel costs ``1 / |P | G|``
of that pair's IoU and the categories below split the loss without remainder:

* ``band_missed`` / ``band_extra``: wrong pixels within ``band_px`` of G's boundary (inside G and
  missed, or outside G and claimed): a mask too thin or too fat;
* ``other_log_touching`` / ``other_log_apart``: claimed pixels, beyond the band, on another object,
  one that touches G (their masks meet after a one-pixel dilation) or not: leakage;
* ``background``: claimed pixels, beyond the band, on no object;
* ``missing_interior``: missed pixels of G beyond the band (mostly a log's part beyond an occluder).

Beside the split, per pair: what the IoU would be with one category right (its missed pixels found,
its claimed ones dropped), whether the object touches another, how wide it is in the image (twice
its largest inscribed radius), and the *grid cap*: the IoU of G itself pushed through the instance
head's logit grid and back (area fractions on the grid, minus one half, resized to camera pixels
bilinearly as the runtime resizes logits, positive where inside), the best any mask at that grid
can score.

:class:`ForegroundErrors` does the same for the fore-/background decision, image by image: the
foreground and background IoU, how many wrong pixels lie within ``band_px`` of a true foreground
boundary (missed or claimed), and the grid cap of the true foreground through the segmentation
head's grid.
"""

from __future__ import annotations

import cv2
import numpy as np

BAND_PX = 3
CATEGORIES = ("band_missed", "band_extra", "other_log_touching", "other_log_apart", "background",
              "missing_interior")
# Rows of the report: a category or the sum of several.
GROUPS = {
    "boundary band": ("band_missed", "band_extra"),
    "another log": ("other_log_touching", "other_log_apart"),
    "missing interior": ("missing_interior",),
    "background": ("background",),
}
WIDTH_BINS_PX = (20.0, 30.0)  # thin < 20 px <= medium < 30 px <= wide


def _band(gt: np.ndarray, band_px: int) -> np.ndarray:
    """Pixels within band_px of the boundary of gt, on either side."""
    gt8 = gt.astype(np.uint8)
    inside = cv2.distanceTransform(gt8, cv2.DIST_L2, 5)        # to the nearest pixel outside
    outside = cv2.distanceTransform(1 - gt8, cv2.DIST_L2, 5)   # to the nearest pixel inside
    return np.where(gt, inside <= band_px, outside <= band_px)


def log_width_px(gt: np.ndarray) -> float:
    """The object's width in the image: twice the largest distance from inside it to outside."""
    if not gt.any():
        return 0.0
    padded = np.pad(gt.astype(np.uint8), 1)
    return 2.0 * float(cv2.distanceTransform(padded, cv2.DIST_L2, 5).max())


def through_grid(gt: np.ndarray, grid_wh: tuple[int, int]) -> np.ndarray:
    """gt pushed through a logit grid of grid_wh = (width, height) cells and back (module doc)."""
    h, w = gt.shape
    fraction = cv2.resize(gt.astype(np.float32), grid_wh, interpolation=cv2.INTER_AREA)
    return cv2.resize(fraction - 0.5, (w, h), interpolation=cv2.INTER_LINEAR) > 0


def neighbours(gt_instances: np.ndarray, obj: int) -> set[int]:
    """The objects that touch obj: their masks meet obj's after a one-pixel dilation."""
    grown = cv2.dilate((gt_instances == obj).astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    return {int(i) for i in np.unique(gt_instances[grown]) if i > 0 and i != obj}


def touches_another(gt_instances: np.ndarray, obj: int) -> bool:
    return bool(neighbours(gt_instances, obj))


def classify(pred: np.ndarray, gt_instances: np.ndarray, obj: int, band_px: int = BAND_PX) -> dict:
    """The wrong pixels of pred against object obj, by category, with the pair's intersection and
    union: {"intersection", "union", "band_missed", ...} (pixel counts), and "touching" (whether
    obj touches another object)."""
    gt = gt_instances == obj
    pred = np.asarray(pred, bool)
    if pred.shape != gt.shape:
        raise ValueError(f"mask is {pred.shape[1]}x{pred.shape[0]}, ground truth {gt.shape[1]}x{gt.shape[0]}")
    band = _band(gt, band_px)
    missed = gt & ~pred
    extra = pred & ~gt
    on = gt_instances[extra & ~band]
    near = neighbours(gt_instances, obj)
    on_touching = np.isin(on, list(near))
    return {
        "touching": bool(near),
        "intersection": int((pred & gt).sum()),
        "union": int((pred | gt).sum()),
        "band_missed": int((missed & band).sum()),
        "band_extra": int((extra & band).sum()),
        "other_log_touching": int(on_touching.sum()),
        "other_log_apart": int(((on > 0) & ~on_touching).sum()),
        "background": int((on == 0).sum()),
        "missing_interior": int((missed & ~band).sum()),
    }


def _iou_with_right(counts: dict, categories) -> float:
    """The pair's IoU with the wrong pixels of `categories` made right."""
    found = sum(counts[c] for c in categories if c in ("band_missed", "missing_interior"))
    dropped = sum(counts[c] for c in categories if c not in ("band_missed", "missing_interior"))
    union = counts["union"] - dropped
    return (counts["intersection"] + found) / union if union else 1.0


def _width_bin(width: float) -> str:
    if width < WIDTH_BINS_PX[0]:
        return f"< {WIDTH_BINS_PX[0]:.0f} px"
    if width < WIDTH_BINS_PX[1]:
        return f"{WIDTH_BINS_PX[0]:.0f}-{WIDTH_BINS_PX[1]:.0f} px"
    return f">= {WIDTH_BINS_PX[1]:.0f} px"


class MaskErrorBreakdown:
    """Accumulates :func:`classify` over (predicted mask, object) pairs; :meth:`summary` reports."""

    def __init__(self, grid_wh: tuple[int, int] | None = None, band_px: int = BAND_PX):
        self.grid_wh = grid_wh
        self.band_px = band_px
        self.pairs: list[dict] = []

    def add(self, pred: np.ndarray, gt_instances: np.ndarray, obj: int) -> None:
        counts = classify(pred, gt_instances, obj, self.band_px)
        gt = gt_instances == obj
        counts["width_px"] = log_width_px(gt)
        if self.grid_wh is not None:
            capped = through_grid(gt, self.grid_wh)
            union = int((capped | gt).sum())
            counts["grid_cap_iou"] = int((capped & gt).sum()) / union if union else 1.0
        self.pairs.append(counts)

    def summary(self) -> dict:
        pairs = self.pairs
        out = {"pairs": len(pairs), "band_px": self.band_px}
        if not pairs:
            return out
        iou = np.array([_iou_with_right(p, ()) for p in pairs])
        out["miou"] = float(iou.mean())
        lost = {c: sum(p[c] / p["union"] for p in pairs if p["union"]) for c in CATEGORIES}
        total = sum(lost.values())
        out["share"] = {c: (lost[c] / total if total else 0.0) for c in CATEGORIES}
        out["miou_if_right"] = {c: float(np.mean([_iou_with_right(p, (c,)) for p in pairs])) for c in CATEGORIES}
        out["groups"] = {
            name: {"share": sum(out["share"][c] for c in cats),
                   "miou_if_right": float(np.mean([_iou_with_right(p, cats) for p in pairs]))}
            for name, cats in GROUPS.items()}
        both = GROUPS["boundary band"] + GROUPS["another log"]
        out["miou_band_and_leakage_right"] = float(np.mean([_iou_with_right(p, both) for p in pairs]))

        def split(key_of) -> dict:
            groups: dict[str, list[int]] = {}
            for i, p in enumerate(pairs):
                groups.setdefault(key_of(p), []).append(i)
            result = {}
            for key, idx in sorted(groups.items()):
                entry = {"pairs": len(idx), "miou": float(iou[idx].mean())}
                if self.grid_wh is not None:
                    entry["grid_cap_iou"] = float(np.mean([pairs[i]["grid_cap_iou"] for i in idx]))
                result[key] = entry
            return result

        out["by_touching"] = split(lambda p: "touching" if p["touching"] else "apart")
        out["by_width"] = split(lambda p: _width_bin(p["width_px"]))
        if self.grid_wh is not None:
            out["grid_wh"] = list(self.grid_wh)
            out["grid_cap_iou"] = float(np.mean([p["grid_cap_iou"] for p in pairs]))
        return out


class ForegroundErrors:
    """Accumulates the fore-/background decision of whole images (module doc)."""

    def __init__(self, grid_wh: tuple[int, int] | None = None, band_px: int = BAND_PX):
        self.grid_wh = grid_wh
        self.band_px = band_px
        self.images = 0
        self.inter = np.zeros(2)   # background, foreground
        self.union = np.zeros(2)
        self.cap_inter = np.zeros(2)
        self.cap_union = np.zeros(2)
        self.wrong = {"band_missed": 0, "band_extra": 0, "missed": 0, "extra": 0}

    @staticmethod
    def _add(inter, union, pred: np.ndarray, gt: np.ndarray) -> None:
        for c, (p, g) in enumerate(((~pred, ~gt), (pred, gt))):
            inter[c] += np.logical_and(p, g).sum()
            union[c] += np.logical_or(p, g).sum()

    def add(self, pred: np.ndarray, gt_instances: np.ndarray) -> None:
        gt = gt_instances > 0
        self.images += 1
        self._add(self.inter, self.union, pred, gt)
        if self.grid_wh is not None:
            self._add(self.cap_inter, self.cap_union, through_grid(gt, self.grid_wh), gt)
        band = _band(gt, self.band_px)
        missed, extra = gt & ~pred, pred & ~gt
        self.wrong["band_missed"] += int((missed & band).sum())
        self.wrong["band_extra"] += int((extra & band).sum())
        self.wrong["missed"] += int(missed.sum())
        self.wrong["extra"] += int(extra.sum())

    def summary(self) -> dict:
        iou = np.where(self.union > 0, self.inter / np.maximum(self.union, 1), 1.0)
        wrong = self.wrong["missed"] + self.wrong["extra"]
        out = {"images": self.images, "band_px": self.band_px, "bg_iou": float(iou[0]), "fg_iou": float(iou[1]),
               "fgbg_iou": float(iou.mean()), "wrong_pixels": wrong,
               "share": {k: (self.wrong[k] / wrong if wrong else 0.0) for k in ("band_missed", "band_extra")},
               "missed_share": self.wrong["missed"] / wrong if wrong else 0.0}
        if self.grid_wh is not None:
            cap = np.where(self.cap_union > 0, self.cap_inter / np.maximum(self.cap_union, 1), 1.0)
            out.update(grid_wh=list(self.grid_wh), grid_cap={"bg_iou": float(cap[0]), "fg_iou": float(cap[1]),
                                                             "fgbg_iou": float(cap.mean())})
        return out


def format_foreground(summary: dict) -> str:
    """The foreground breakdown as one plain line."""
    line = (f"foreground errors: {summary['images']} images, fg {summary['fg_iou']:.4f} bg {summary['bg_iou']:.4f} "
            f"fg/bg {summary['fgbg_iou']:.4f}; of the wrong pixels {100 * summary['missed_share']:.1f} % missed "
            f"foreground, within {summary['band_px']} px of a true boundary "
            f"{100 * (summary['share']['band_missed'] + summary['share']['band_extra']):.1f} % "
            f"({100 * summary['share']['band_missed']:.1f} % missed)")
    if "grid_cap" in summary:
        w, h = summary["grid_wh"]
        c = summary["grid_cap"]
        line += f"; the true foreground through the {w}x{h} grid: fg {c['fg_iou']:.4f} fg/bg {c['fgbg_iou']:.4f}"
    return line


def format_table(summary: dict) -> str:
    """The breakdown as Markdown (docs/benchmarks.md's tables)."""
    if not summary.get("pairs"):
        return "mask errors: no pairs"
    lines = [f"mask errors: {summary['pairs']} pairs, mIoU {summary['miou']:.4f}, band {summary['band_px']} px",
             "", "| lost IoU lies in | share | mIoU if that part were right |", "|---|---|---|"]
    for name, g in summary["groups"].items():
        lines.append(f"| {name} | {100 * g['share']:.1f} % | {g['miou_if_right']:.4f} |")
    for c in CATEGORIES:
        lines.append(f"| &nbsp; {c} | {100 * summary['share'][c]:.1f} % | {summary['miou_if_right'][c]:.4f} |")
    lines.append(f"| band and another log together | | {summary['miou_band_and_leakage_right']:.4f} |")
    cap = "grid_cap_iou" in summary
    lines += ["", "| objects | pairs | mIoU |" + (" grid cap |" if cap else ""),
              "|---|---|---|" + ("---|" if cap else "")]
    for table in ("by_touching", "by_width"):
        for key, e in summary[table].items():
            lines.append(f"| {key} | {e['pairs']} | {e['miou']:.4f} |" + (f" {e['grid_cap_iou']:.4f} |" if cap else ""))
    if cap:
        w, h = summary["grid_wh"]
        lines.append(f"| all, true masks through the {w}x{h} grid | {summary['pairs']} | {summary['grid_cap_iou']:.4f} |")
    return "\n".join(lines)
