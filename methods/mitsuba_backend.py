"""One place that chooses the Mitsuba variant, so every ray cast in the suite
(G-buffer, shadow rays, shadow maps, truth) runs on the same back end."""

from __future__ import annotations

import os

_VARIANT_ENV = "PENUMBRA_MI_VARIANT"
DEFAULT_VARIANT = "llvm_ad_rgb"


class BackendError(RuntimeError):
    """Mitsuba could not be loaded in the requested variant."""


def mitsuba():
    """Return the ``mitsuba`` module with the suite's variant set.

    ``llvm_ad_rgb`` needs a shared libLLVM >= 16 at run time (Debian 12's
    LLVM 15 aborts inside drjit). ``PENUMBRA_MI_VARIANT=scalar_rgb`` works
    without LLVM, far slower.
    """
    import mitsuba as mi

    variant = os.environ.get(_VARIANT_ENV, DEFAULT_VARIANT)
    if mi.variant() == variant:
        return mi
    try:
        mi.set_variant(variant)
    except Exception as exc:  # drjit raises ImportError/RuntimeError/AttributeError
        hint = ""
        if variant.startswith("llvm"):
            hint = (" The llvm variants need a shared libLLVM >= 16: on Debian/Ubuntu "
                    "`apt-get install libllvm19` (tools/setup does this), or set "
                    f"{_VARIANT_ENV}=scalar_rgb to run without LLVM (much slower).")
        raise BackendError(f"cannot use Mitsuba variant {variant!r}: {exc}.{hint}") from exc
    return mi


def versions() -> dict[str, str]:
    import drjit as dr
    import mitsuba as mi
    import numpy as np

    return {"mitsuba": mi.__version__, "drjit": dr.__version__, "numpy": np.__version__,
            "variant": os.environ.get(_VARIANT_ENV, DEFAULT_VARIANT)}
