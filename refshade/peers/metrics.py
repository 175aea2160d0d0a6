"""Image comparison metrics, one record per comparison.

All inputs are linear RGB in [0, 1] (H, W, 3). SSIM (scikit-image) runs on them
with ``data_range=1`` and ``channel_axis=-1``. For CIEDE2000 the linear values are
read as linear sRGB (Rec. 709 primaries, D65): converted to CIE XYZ with the sRGB
matrix (no transfer function, they are already linear), then to CIELAB under D65,
then ``colour.delta_E(..., method="CIE 2000")``. An image from a renderer that
writes display values (pyrender's ``pow(c, 1/2.2)``) is decoded to linear first by
its harness, so every comparison uses the same path.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from refshade.image import interior_mask

__all__ = ["Metrics", "compare_images", "interior_mask", "linear_to_lab"]

LEVEL = 1.0 / 255.0


@dataclass
class Metrics:
    """How far ``test`` is from ``reference`` over the compared pixels.

    ssim : mean SSIM over the pixels (1 = identical)
    ciede2000_mean, ciede2000_max : CIEDE2000 colour difference (0 = identical)
    psnr : dB, for a peak of 1 (inf when identical)
    rmse, mean_abs, max_abs : linear units
    share_over_1_255 : pixels whose largest channel difference exceeds 1/255
    pixels : how many pixels were compared
    """

    ssim: float
    ciede2000_mean: float
    ciede2000_max: float
    psnr: float
    rmse: float
    mean_abs: float
    max_abs: float
    share_over_1_255: float
    pixels: int


def linear_to_lab(rgb: np.ndarray) -> np.ndarray:
    """Linear sRGB (any leading shape) to CIELAB (D65), through colour-science."""
    import colour

    srgb = colour.RGB_COLOURSPACES["sRGB"]
    xyz = colour.RGB_to_XYZ(rgb, srgb, apply_cctf_decoding=False)
    return colour.XYZ_to_Lab(xyz, srgb.whitepoint)


def _check(name: str, image: np.ndarray) -> np.ndarray:
    image = np.asarray(image, dtype=np.float64)
    if image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"{name}: expected an (H, W, 3) image, got shape {image.shape}")
    if not np.all(np.isfinite(image)):
        raise ValueError(f"{name}: holds NaN or infinite values")
    return image


def compare_images(reference: np.ndarray, test: np.ndarray,
                   mask: np.ndarray | None = None) -> Metrics:
    """All metrics of ``test`` against ``reference`` over ``mask`` (all pixels if None).

    Raises ValueError on NaN or infinite input, or shapes that differ.
    """
    reference, test = _check("reference", reference), _check("test", test)
    if reference.shape != test.shape:
        raise ValueError(f"shapes differ: {reference.shape} and {test.shape}")
    mask = np.ones(reference.shape[:2], dtype=bool) if mask is None else np.asarray(mask, bool)
    if not mask.any():
        raise ValueError("the mask selects no pixel")
    from skimage.metrics import structural_similarity

    _, ssim_map = structural_similarity(reference, test, data_range=1.0, channel_axis=-1, full=True)
    diff = np.abs(reference - test)[mask]
    mse = float(np.mean(diff**2))
    import colour

    delta_e = colour.delta_E(linear_to_lab(reference[mask]), linear_to_lab(test[mask]),
                             method="CIE 2000")
    return Metrics(
        ssim=float(ssim_map.mean(axis=-1)[mask].mean()),
        ciede2000_mean=float(np.mean(delta_e)), ciede2000_max=float(np.max(delta_e)),
        psnr=float("inf") if mse == 0 else float(10 * np.log10(1.0 / mse)),
        rmse=float(np.sqrt(mse)), mean_abs=float(diff.mean()), max_abs=float(diff.max()),
        share_over_1_255=float(np.mean(diff.max(axis=-1) > LEVEL)), pixels=int(mask.sum()))
