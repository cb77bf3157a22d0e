"""One place that chooses the Mitsuba variant, so every ray cast in the suite
(G-buffer, shadow rays, shadow maps, truth) runs on the same back end."""

from __future__ import annotations

import os

_VARIANT_ENV = "PENUMBRA_MI_VARIANT"
DEFAULT_VARIANT = "llvm_ad_rgb"


# The variants the suite runs on: its ray casts, shadow maps and truth are
# vectorized drjit kernels over RGB spectra. Scalar variants cannot take
# whole arrays (a TypeError in the first ray cast), mono and spectral ones
# load but fail inside Mitsuba's emitter sampling (std::bad_cast).
SUPPORTED_VARIANTS = ("llvm_ad_rgb", "cuda_ad_rgb")


class BackendError(RuntimeError):
    """Mitsuba could not be loaded in the requested variant."""


def variant() -> str:
    """The variant asked for: ``PENUMBRA_MI_VARIANT``, or the default where it is unset or empty."""
    return os.environ.get(_VARIANT_ENV) or DEFAULT_VARIANT


def check_variant() -> str:
    """The variant asked for, refused up front (``BackendError``) unless the
    suite supports it; Mitsuba is not imported."""
    v = variant()
    if v not in SUPPORTED_VARIANTS:
        raise BackendError(f"{_VARIANT_ENV}={v!r}: variant not supported (supported: "
                           f"{', '.join(SUPPORTED_VARIANTS)}; the suite's kernels need a vectorized RGB variant)")
    return v


def mitsuba():
    """Return the ``mitsuba`` module with the suite's variant set.

    ``llvm_ad_rgb`` needs a shared libLLVM >= 16 at run time (Debian 12's
    LLVM 15 aborts inside drjit); ``cuda_ad_rgb`` needs an NVIDIA GPU.
    Other variants are refused (``check_variant``).
    """
    variant = check_variant()
    import mitsuba as mi

    if mi.variant() == variant:
        return mi
    try:
        mi.set_variant(variant)
    except Exception as exc:  # drjit raises ImportError/RuntimeError/AttributeError
        hint = ""
        if variant.startswith("llvm"):
            hint = (" The llvm variants need a shared libLLVM >= 16: on Debian/Ubuntu "
                    "`apt-get install libllvm19` (tools/setup does this), or set "
                    f"{_VARIANT_ENV}=cuda_ad_rgb on a machine with an NVIDIA GPU.")
        raise BackendError(f"cannot use Mitsuba variant {variant!r}: {str(exc).rstrip('.')}.{hint}") from exc
    return mi


def versions() -> dict[str, str]:
    import drjit as dr
    import mitsuba as mi
    import numpy as np

    return {"mitsuba": mi.__version__, "drjit": dr.__version__, "numpy": np.__version__,
            "variant": variant()}
