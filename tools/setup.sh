#!/usr/bin/env bash
# Idempotent set-up: a shared libLLVM >= 16 for Mitsuba's llvm variant, a
# virtual environment in .venv, and this package installed into it
# (editable, with the test extras). Safe to run before every command.
set -euo pipefail
cd "$(dirname "$0")/.."

PYTHON=${PYTHON:-python3}
say() { printf 'setup: %s\n' "$*" >&2; }
die() { printf 'setup: error: %s\n' "$*" >&2; exit 1; }

command -v "$PYTHON" >/dev/null || die "no $PYTHON on PATH: install Python 3.11 or newer (or set PYTHON=...)"
"$PYTHON" -c 'import sys; sys.exit(sys.version_info < (3, 11))' \
  || die "$("$PYTHON" --version 2>&1) is too old: penumbra needs Python >= 3.11 (set PYTHON=...)"

as_root() { if [ "$(id -u)" = 0 ]; then "$@"; elif command -v sudo >/dev/null; then sudo "$@"; else return 1; fi; }
apt_updated=0
apt_install() {
  command -v apt-get >/dev/null || return 1
  if [ $apt_updated = 0 ]; then as_root apt-get update -qq || return 1; apt_updated=1; fi
  DEBIAN_FRONTEND=noninteractive as_root apt-get install -y -qq "$@" >/dev/null
}

# 1. libLLVM >= 16. drjit's llvm back end aborts with LLVM 15 (Debian 12's
#    default) inside drjit ("Cannot select ... fminimum"); 19 works.
have_llvm() {
  if [ -n "${DRJIT_LIBLLVM_PATH:-}" ] && [ -f "$DRJIT_LIBLLVM_PATH" ]; then return 0; fi
  local f
  for f in $( (ldconfig -p 2>/dev/null | awk '{print $NF}'; ls /usr/lib/*/libLLVM*.so* /usr/lib/libLLVM*.so* /usr/lib/llvm-*/lib/libLLVM*.so* 2>/dev/null) | sort -u); do
    case "$(basename "$f")" in
      libLLVM-1[6-9]*|libLLVM-[2-9][0-9]*|libLLVM.so.1[6-9]*|libLLVM.so.[2-9][0-9]*) return 0 ;;
    esac
  done
  return 1
}
if ! have_llvm; then
  say "no libLLVM >= 16 found; installing Debian's libllvm19"
  apt_install libllvm19 || die "cannot install libllvm19 (no apt-get, or not root). Install a shared libLLVM >= 16 \
(Debian/Ubuntu: 'apt-get install libllvm19'; elsewhere your distribution's LLVM 16-20 package) or point \
DRJIT_LIBLLVM_PATH at one; or, on a machine with an NVIDIA GPU, run with PENUMBRA_MI_VARIANT=cuda_ad_rgb."
  have_llvm || die "libllvm19 was installed but no libLLVM >= 16 is visible to the loader"
fi

# 2. The virtual environment. Debian's python3 needs python3-venv for ensurepip.
if [ ! -x .venv/bin/python ]; then
  if ! "$PYTHON" -m venv .venv 2>/dev/null; then
    rm -rf .venv
    say "python venv is missing ensurepip; installing python3-venv"
    apt_install python3-venv || die "'$PYTHON -m venv' failed and python3-venv could not be installed"
    "$PYTHON" -m venv .venv || die "'$PYTHON -m venv .venv' failed"
  fi
fi

# 3. The package, reinstalled only when pyproject.toml changed.
stamp=.venv/.penumbra-installed
want=$(sha256sum pyproject.toml | cut -d' ' -f1)
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  say "installing penumbra-bench and its dependencies into .venv"
  .venv/bin/python -m pip install --quiet --disable-pip-version-check --upgrade pip >/dev/null 2>&1 || true
  .venv/bin/python -m pip install --quiet --disable-pip-version-check -e '.[test]' \
    || die "pip install failed (see above)"
  echo "$want" > "$stamp"
fi

# 4. Chromium, for the test that opens the report's index.html in a real browser (tests/test_report.py).
#    Debian's package, through apt like the rest; never a browser downloaded from elsewhere. Where it cannot
#    be installed, say so here: the browser test then fails (it never skips), naming the same fix.
#    PENUMBRA_NO_BROWSER=1 skips this step for machines that only run the benchmark.
have_chromium() { [ -n "${PENUMBRA_CHROMIUM:-}" ] && command -v "$PENUMBRA_CHROMIUM" >/dev/null || command -v chromium >/dev/null || command -v chromium-browser >/dev/null; }
if [ "${PENUMBRA_NO_BROWSER:-0}" != 1 ] && ! have_chromium; then
  say "no Chromium found; installing Debian's chromium for the report's browser test"
  if ! apt_install chromium || ! have_chromium; then
    say "WARNING: could not install chromium (no apt-get, or not root): the browser test in tests/test_report.py \
will FAIL. Install Debian's chromium package (apt-get install chromium) or set PENUMBRA_CHROMIUM to a Chromium binary."
  fi
fi

# 5. The Mitsuba variant really loads (fails here, with the reason, rather than mid-run).
.venv/bin/python -c 'from methods.mitsuba_backend import mitsuba; mitsuba()' \
  || die "Mitsuba could not start its variant (see above)"
