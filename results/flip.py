"""LDR-FLIP (Andersson et al. 2020) in numpy: a port of NVIDIA's C++ FLIP
(``src/cpp/FLIP.h`` of github.com/NVlabs/flip, as the ``flip-evaluator``
1.7 package runs it: ``evaluate(ref, test, "LDR", inputsRGB=True)``), step
for step and in float32 like the original, so that the map agrees with the
package's to float32 rounding (``tests/test_flip.py`` checks it pixel by
pixel against the package).

The steps, FLIP.h's constants in brackets:

1. sRGB-encoded input -> linear RGB (IEC 61966-2-1: ``c / 12.92`` at or
   below 0.04045, else ``((c + 0.055) / 1.055) ** 2.4``), clamped to [0, 1];
   -> XYZ (D65) -> YCxCz (the XYZ divided by the D65 white, then
   ``Y = 116 y - 16, Cx = 500 (x - y), Cz = 200 (y - z)``).
2. The contrast-sensitivity filters, one per YCxCz channel: sums of
   Gaussians ``a sqrt(pi / b) exp(-pi^2 r^2 / b)`` in degrees of visual
   angle (Y: a 1, b 0.0047; Cx: a 1, b 0.0053; Cz: a 34.1, b 0.04 plus
   a 13.5, b 0.025), sampled at 1/ppd, radius ``ceil(3 sqrt(0.04 / (2
   pi^2)) ppd)`` pixels (10 at 67 PPD). Each Gaussian is separable; Cz's
   sum of two is filtered as two separable Gaussians whose 1-D weights are
   ``sqrt(a sqrt(pi / b)) exp(...)`` and summed after the second pass
   (FLIP's ``misc/separatedConvolutions.pdf``). Y's and Cx's 1-D weights
   are normalised to sum 1, Cz's two by ``1 / sqrt(s1^2 + s2^2)``.
3. The filtered YCxCz -> XYZ -> linear RGB, clamped to [0, 1] -> XYZ ->
   CIELAB (D65 white; cube root above (6/29)^3, ``x / (3 (6/29)^2) + 4/29``
   below) -> Hunt-adjusted ``(L, 0.01 L a, 0.01 L b)`` -> HyAB distance
   ``|dL| + sqrt(da^2 + db^2)`` between reference and test -> raised to
   qc = 0.7 -> remapped to [0, 1]: values below ``pc cmax`` (pc = 0.4; cmax
   = HyAB of Hunt-adjusted green and blue, to the 0.7) linearly to [0, pt]
   (pt = 0.95), the rest linearly from pt to 1 at cmax.
4. The feature detectors on the achromatic channel normalised to [0, 1]
   (``(Y + 16) / 116`` of the *unfiltered* YCxCz): a Gaussian of standard
   deviation ``0.5 w ppd`` pixels (w = 0.082), radius ``ceil(3 sigma)``
   (9 at 67 PPD), its first derivative (edges) and second derivative
   (points), each separable: an x-derivative times a y-Gaussian and the
   transpose. The Gaussian's weights sum to 1; the derivatives' positive
   weights to 1 and negative ones to -1. Edge and point magnitudes are the
   2-norms of the x and y responses; the feature difference is
   ``(max(|edge_ref - edge_test|, |point_ref - point_test|) / sqrt 2) **
   qf`` with qf = 0.5.
5. FLIP = colour difference ** (1 - feature difference).

Every convolution replicates the border pixel (FLIP clamps the index to the
image), so an image narrower than a filter is filtered as if its edge
pixels went on. Sums run tap by tap from the left (top) end of the kernel,
products and sums rounded to float32 as the C++ does (no fused
multiply-add: the package's binary has none). ``powf`` is numpy's float32
power, which is C's ``powf`` where numpy has no SIMD power of its own (on
this AVX2 machine: equal to libm's on every one of 20,000 values tried);
the filter weights' ``expf`` is float64 ``exp`` of the float32 argument,
rounded once (the same weights as libm's ``expf``). Measured against the
package: 6 of 65,536 pixels of a random 256^2 pair differ, by one float32
ulp (6e-8); of 12 maps of images the suite rendered at 256^2 (four scenes,
three methods against exact clipping), 17 of 786,432 pixels, by at most 3.0e-8
(``tests/test_flip.py``)."""

from __future__ import annotations

import hashlib
import math
import threading
from collections import OrderedDict
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

F = np.float32

# FLIP.h: xFLIPConstants
QC, PC, PT, W, QF = F(0.7), F(0.4), F(0.95), F(0.082), F(0.5)
PI = F(3.14159265358979)
PI_SQ = F(PI * PI)
# FLIP.h: xGaussianConstants (a1, b1 per YCxCz channel; a2, b2: the second Gaussian, Cz's only nonzero one)
A1 = (F(1.0), F(1.0), F(34.1))
B1 = (F(0.0047), F(0.0053), F(0.04))
A2 = (F(0.0), F(0.0), F(13.5))
B2 = (F(1.0e-5), F(1.0e-5), F(0.025))
WHITE = np.array([0.950428545, 1.0, 1.088900371], dtype=F)  # DEFAULT_ILLUMINANT (D65)
INV_WHITE = np.array([1.052156925, 1.0, 0.918357670], dtype=F)  # INV_DEFAULT_ILLUMINANT
# linear sRGB -> XYZ (rows), as FLIP.h writes it: float32 quotients of float32 integers
RGB_TO_XYZ = np.array([[F(10135552.0) / F(24577794.0), F(8788810.0) / F(24577794.0), F(4435075.0) / F(24577794.0)],
                       [F(2613072.0) / F(12288897.0), F(8788810.0) / F(12288897.0), F(887015.0) / F(12288897.0)],
                       [F(1425312.0) / F(73733382.0), F(8788810.0) / F(73733382.0), F(70074185.0) / F(73733382.0)]],
                      dtype=F)
XYZ_TO_RGB = np.array([[3.241003275, -1.537398934, -0.498615861],
                       [-0.969224334, 1.875930071, 0.041554224],
                       [0.055639423, -0.204011202, 1.057148933]], dtype=F)


def _powf(x: np.ndarray, y) -> np.ndarray:
    """float32 ``x ** y`` (numpy's float32 power: C's ``powf``, the function FLIP calls)."""
    return np.power(x, np.asarray(y, dtype=F))


def _expf(x) -> F:
    return F(math.exp(float(F(x))))


def _mat(m: np.ndarray, c: np.ndarray) -> np.ndarray:
    """``m @ c`` per pixel for [3, ...] channel-first ``c``, as ``a11 * x + a12 * y + a13 * z`` in float32."""
    return np.stack([m[i, 0] * c[0] + m[i, 1] * c[1] + m[i, 2] * c[2] for i in range(3)])


def _srgb_to_linear(c: np.ndarray) -> np.ndarray:
    return np.where(c <= F(0.04045), c / F(12.92), _powf((c + F(0.055)) / F(1.055), F(2.4)))


def _xyz_to_ycxcz(xyz: np.ndarray) -> np.ndarray:
    x, y, z = (xyz[i] * INV_WHITE[i] for i in range(3))
    return np.stack([F(116.0) * y - F(16.0), F(500.0) * (x - y), F(200.0) * (y - z)])


def _ycxcz_to_xyz(c: np.ndarray) -> np.ndarray:
    y = (c[0] + F(16.0)) / F(116.0)
    x = y + c[1] / F(500.0)
    z = y - c[2] / F(200.0)
    return np.stack([x * WHITE[0], y * WHITE[1], z * WHITE[2]])


def _xyz_to_lab(xyz: np.ndarray) -> np.ndarray:
    delta = F(6.0) / F(29.0)
    delta_square = delta * delta
    delta_cube = delta * delta_square
    factor = F(1.0) / (F(3.0) * delta_square)
    term = F(4.0) / F(29.0)
    f = [None] * 3
    for i in range(3):
        v = xyz[i] * INV_WHITE[i]
        f[i] = np.where(v > delta_cube, _powf(v, F(1.0) / F(3.0)), factor * v + term)
    return np.stack([F(116.0) * f[1] - F(16.0), F(500.0) * (f[0] - f[1]), F(200.0) * (f[1] - f[2])])


def _hunt(lab: np.ndarray) -> np.ndarray:
    scale = F(0.01) * lab[0]
    return np.stack([lab[0], scale * lab[1], scale * lab[2]])


def _hyab(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    da, db = p[1] - q[1], p[2] - q[2]
    return np.abs(p[0] - q[0]) + np.sqrt(da * da + db * db)


@lru_cache(maxsize=None)
def _cmax() -> tuple[F, F]:
    """FLIP's largest colour difference (green against blue, Hunt-adjusted HyAB to the qc) and pc times it."""
    green, blue = (_hunt(_xyz_to_lab(_mat(RGB_TO_XYZ, np.array(c, dtype=F).reshape(3, 1)))) for c in
                   ((0, 1, 0), (0, 0, 1)))
    cmax = _powf(_hyab(green, blue), QC)[0]
    return cmax, PC * cmax


def _ppd32(ppd) -> F:
    ppd = float(ppd)
    if not (math.isfinite(ppd) and ppd > 0):
        raise ValueError(f"ppd: pixels per degree must be positive and finite, got {ppd}")
    return F(ppd)  # the package takes ppd as a C++ float


@lru_cache(maxsize=16)
def spatial_filters(ppd: F) -> np.ndarray:
    """The four 1-D contrast-sensitivity weight rows [Y, Cx, Cz's first, Cz's second Gaussian], [4, 2r + 1]."""
    radius = int(math.ceil(F(F(3.0) * np.sqrt(max(B1 + B2) / (F(2.0) * PI_SQ))) * ppd))
    delta = F(1.0) / ppd
    rows = np.zeros((4, 2 * radius + 1), dtype=F)
    sums = [F(0.0)] * 4
    for k in range(2 * radius + 1):
        x = F(k - radius) * delta
        x2 = x * x
        g = lambda a, b: _expf(-PI_SQ * x2 / b) * F(a * np.sqrt(PI / b))  # noqa: E731 (FLIP's Gaussian)
        gs = lambda a, b: _expf(-PI_SQ * x2 / b) * np.sqrt(a * np.sqrt(PI / b))  # noqa: E731 (GaussianSqrt)
        values = (g(A1[0], B1[0]), g(A1[1], B1[1]), gs(A1[2], B1[2]), gs(A2[2], B2[2]))
        for i, v in enumerate(values):
            rows[i, k] = v
            sums[i] = F(sums[i] + F(v))
    norm_y, norm_cx = F(1.0) / sums[0], F(1.0) / sums[1]
    norm_cz = F(1.0) / np.sqrt(sums[2] * sums[2] + sums[3] * sums[3])
    rows = rows * np.array([norm_y, norm_cx, norm_cz, norm_cz], dtype=F)[:, None]
    rows.flags.writeable = False  # cached: shared by every call at this ppd
    return rows


@lru_cache(maxsize=16)
def feature_filters(ppd: F) -> np.ndarray:
    """The 1-D feature weight rows [Gaussian, its 1st derivative, its 2nd derivative], [3, 2r + 1]."""
    sigma = F(F(0.5) * W) * ppd
    radius = int(math.ceil(F(3.0) * sigma))
    rows = np.zeros((3, 2 * radius + 1), dtype=F)
    g_sum = dg_pos = dg_neg = ddg_pos = ddg_neg = F(0.0)
    for k in range(2 * radius + 1):
        x = F(k - radius)
        g = _expf(-(x * x) / (F(2.0) * sigma * sigma))
        g_sum = F(g_sum + g)
        dg = F(-x * g)
        if dg > 0:
            dg_pos = F(dg_pos + dg)
        else:
            dg_neg = F(dg_neg - dg)
        ddg = F((x * x / (sigma * sigma) - F(1.0)) * g)
        if ddg > 0:
            ddg_pos = F(ddg_pos + ddg)
        else:
            ddg_neg = F(ddg_neg - ddg)
        rows[:, k] = (g, dg, ddg)
    rows[0] /= g_sum
    rows[1] /= np.where(rows[1] > 0, dg_pos, dg_neg)
    rows[2] /= np.where(rows[2] > 0, ddg_pos, ddg_neg)
    rows.flags.writeable = False  # cached: shared by every call at this ppd
    return rows


def _pad_edge(channels: np.ndarray, radius: int, axis: int) -> np.ndarray:
    """[C, H, W] ``channels`` with ``radius`` copies of the border pixel added at both ends of ``axis``."""
    n = channels.shape[axis]
    shape = list(channels.shape)
    shape[axis] = n + 2 * radius
    out = np.empty(shape, dtype=channels.dtype)
    inner, before, after = ([slice(None)] * 3 for _ in range(3))
    inner[axis], before[axis], after[axis] = slice(radius, radius + n), slice(0, radius), slice(radius + n, None)
    first, last = [slice(None)] * 3, [slice(None)] * 3
    first[axis], last[axis] = slice(0, 1), slice(n - 1, n)
    out[tuple(inner)] = channels
    out[tuple(before)] = channels[tuple(first)]
    out[tuple(after)] = channels[tuple(last)]
    return out


def _convolve(channels: np.ndarray, weights: np.ndarray, axis: int) -> np.ndarray:
    """Each channel of [C, H, W] ``channels`` convolved along ``axis`` (1: y, 2: x) with its row of [C, taps]
    ``weights``, the border pixel replicated; summed tap by tap from the first, in float32 (one multiply
    and one add over the whole stack a tap: at 256^2 the stack stays in cache, and blocks of rows
    measured no faster)."""
    n = channels.shape[axis]
    taps = weights.shape[1]
    padded = _pad_edge(channels, taps // 2, axis)
    wk = [np.ascontiguousarray(weights[:, k]).reshape(-1, 1, 1) for k in range(taps)]
    out = np.empty_like(channels)
    tmp = np.empty_like(channels)
    for k in range(taps):
        window = padded[:, k:k + n, :] if axis == 1 else padded[:, :, k:k + n]
        if k == 0:
            np.multiply(window, wk[0], out=out)  # FLIP's 0 + w x: the same value
        else:
            np.multiply(window, wk[k], out=tmp)
            out += tmp
    return out


def check_image(name: str, a, shape: tuple | None = None, shape_of: str = "reference") -> np.ndarray:
    """``a`` as an array, after checking it is a finite [H, W, 3] image (of ``shape``, ``shape_of``'s, when
    given); the error names ``name``."""
    a = np.asarray(a)
    if a.ndim != 3 or a.shape[-1] != 3:
        raise ValueError(f"{name}: expected an [H, W, 3] RGB image, got shape {a.shape}")
    if shape is not None and a.shape != shape:
        raise ValueError(f"{name}: shape {a.shape} differs from {shape_of}'s {shape}")
    if a.shape[0] == 0 or a.shape[1] == 0:
        raise ValueError(f"{name}: the image is empty, shape {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"{name}: holds {int((~np.isfinite(a)).sum())} non-finite value(s)")
    return a


@dataclass(frozen=True, eq=False)
class Perceived:
    """One image as FLIP compares it: the Hunt-adjusted CIELAB of its CSF-filtered colours ([3, H, W]) and
    its edge and point magnitudes ([H, W] each). FLIP's map is a function of two of these."""

    lab: np.ndarray
    edge: np.ndarray
    point: np.ndarray


def perceive(image: np.ndarray, ppd: F) -> Perceived:
    """Steps 1-4 of the module's list for one float32 [H, W, 3] image in [0, 1] (checked by the caller)."""
    linear = np.clip(_srgb_to_linear(image.transpose(2, 0, 1)), F(0.0), F(1.0))
    ycxcz = _xyz_to_ycxcz(_mat(RGB_TO_XYZ, linear))
    # colour: the CSF filters, x then y; Cz goes through both of its Gaussians
    s = spatial_filters(ppd)
    f = _convolve(_convolve(ycxcz[[0, 1, 2, 2]], s, 2), s, 1)  # [Y, Cx, Cz's first, Cz's second]
    lin = np.clip(_mat(XYZ_TO_RGB, _ycxcz_to_xyz(np.stack([f[0], f[1], f[2] + f[3]]))), F(0.0), F(1.0))
    lab = _hunt(_xyz_to_lab(_mat(RGB_TO_XYZ, lin)))
    # features: the achromatic channel in [0, 1]; an x pass (1st, 2nd derivative, Gaussian), a y pass
    g = feature_filters(ppd)
    y = ycxcz[0] * (F(1.0) / F(116.0)) + F(16.0) / F(116.0)
    first = _convolve(np.broadcast_to(y, (3,) + y.shape), g[[1, 2, 0]], 2)  # [dx, ddx, Gaussian]
    # [dx, ddx, dy, ddy]: the x responses Gaussian-filtered in y, and the Gaussian's y derivatives
    dx, ddx, dy, ddy = _convolve(first[[0, 1, 2, 2]], g[[0, 0, 1, 2]], 1)
    return Perceived(lab, np.sqrt(dx * dx + dy * dy), np.sqrt(ddx * ddx + ddy * ddy))


def flip_of(reference: Perceived, test: Perceived) -> np.ndarray:
    """Step 5 and the colour remap of step 3: the LDR-FLIP map of two perceived images."""
    cmax, pccmax = _cmax()
    colour = _powf(_hyab(reference.lab, test.lab), QC)
    colour = np.where(colour < pccmax, colour * (PT / pccmax),
                      PT + ((colour - pccmax) / (cmax - pccmax)) * (F(1.0) - PT))
    norm = F(1.0) / np.sqrt(F(2.0))
    feature = _powf(norm * np.maximum(np.abs(reference.edge - test.edge), np.abs(reference.point - test.point)), QF)
    return _powf(colour, F(1.0) - feature)


# The last few references' perceived images, by content: a reference is scored against many test images
# (each cell against its scene's truth and exact image; the report's maps against one reference), and its
# half of FLIP is as dear as the test's. Keyed by a hash of the float32 bytes, shape and ppd, so a hit is the
# same computation's result (bit for bit what it would recompute).
_REFERENCES: OrderedDict = OrderedDict()
REFERENCE_CACHE_SIZE = 4
_REFERENCES_LOCK = threading.Lock()  # Dask's threaded workers may score two cells at once


def _perceived_reference(image: np.ndarray, ppd: F) -> Perceived:
    key = (image.shape, float(ppd), hashlib.blake2b(image.tobytes(), digest_size=16).digest())
    with _REFERENCES_LOCK:
        hit = _REFERENCES.get(key)
        if hit is not None:
            _REFERENCES.move_to_end(key)
            return hit
    hit = perceive(image, ppd)
    for a in (hit.lab, hit.edge, hit.point):
        a.flags.writeable = False  # shared by later calls
    with _REFERENCES_LOCK:
        _REFERENCES[key] = hit
        while len(_REFERENCES) > REFERENCE_CACHE_SIZE:
            _REFERENCES.popitem(last=False)
    return hit


def ldr_flip(reference, test, ppd: float) -> np.ndarray:
    """LDR-FLIP map (float32 [H, W], in [0, 1]) of ``test`` against ``reference``: [H, W, 3] sRGB-encoded
    display values in [0, 1] (taken as float32, as the package takes them), seen at ``ppd`` pixels per
    degree. What ``flip_evaluator.evaluate(reference, test, "LDR", inputsRGB=True, applyMagma=False,
    parameters={"ppd": ppd})[0][..., 0]`` gives, to float32 rounding (the package would clamp values
    outside [0, 1] after decoding them; here they are an error). The reference's half of the work is
    kept for the next call with the same reference (the last ``REFERENCE_CACHE_SIZE`` references)."""
    reference = check_image("reference", reference)
    test = check_image("test", test, reference.shape)
    images = []
    for name, a in (("reference", reference), ("test", test)):
        a = np.ascontiguousarray(a, dtype=F)
        if a.min() < 0 or a.max() > 1:
            raise ValueError(f"{name}: LDR-FLIP takes display values in [0, 1], got values in "
                             f"[{a.min()}, {a.max()}]")
        images.append(a)
    ppd = _ppd32(ppd)
    return flip_of(_perceived_reference(images[0], ppd), perceive(images[1], ppd))
