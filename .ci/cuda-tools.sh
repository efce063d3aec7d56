#!/usr/bin/env bash
# cuda-tools.sh: install what `--features cuda` needs to BUILD on a machine
# without a CUDA toolkit or GPU, and print the environment for it.
#
#   exports="$(bash .ci/cuda-tools.sh)" && eval "$exports"
#
# (Assign first, then eval: a bare `eval "$(...)"` hides a failure from set -e.)
#
# Installs, under ${WAVESPH_TOOLS:-$HOME/.cache/wavesph-tools}:
#   nvcc-13.0.88/venv  a Python venv with NVIDIA's PyPI nvcc 13.0.88
#                      (nvidia-cuda-nvcc + -crt + nvvm + cuda-runtime, all pinned:
#                      nvcc 13.0 writes PTX ISA 9.0, the newest that the GPU
#                      machine's driver 580 loads; nvcc 13.1+ writes ISA 9.1+).
#                      The toolkit root is .../site-packages/nvidia/cu13
#                      (bin/nvcc, include/, nvvm/bin/cicc, nvvm/libdevice/).
#   libcuda/lib64      libcuda.so from Debian's non-free `libcuda1` (downloaded
#                      with a private apt source list and extracted, never
#                      installed: the system's apt config is not touched), for
#                      cust's link step and for running test binaries, where cust
#                      then reports NoDevice.
#
# Prints on stdout (progress goes to stderr):
#   NVCC               the real path of nvcc. nvcc finds cicc, ptxas and its
#                      headers from its own location (bin/nvcc.profile), so no
#                      other variable is needed, but it must not be called via a
#                      symlink. It needs a host compiler: `gcc`/`g++` on PATH.
#   CUDA_PATH          the toolkit root (build.rs falls back to $CUDA_PATH/bin/nvcc).
#   CUDA_LIBRARY_PATH  read by cust's find_cuda_helper, which links DIR/lib64.
#   LD_LIBRARY_PATH    DIR/lib64 prepended, unless the system already has a
#                      libcuda.so.1 (a real driver, e.g. the GPU machine), which
#                      must not be shadowed.
#
# Idempotent: each part is redone only if its stamp file is missing or its
# check fails; a second run takes well under a second. Needs network to PyPI
# and Debian's archive only on the first run.
set -euo pipefail

CUDA_PIP_VERSION=13.0.88
TOOLS="${WAVESPH_TOOLS:-$HOME/.cache/wavesph-tools}"

log() { echo "cuda-tools: $*" >&2; }
die() { log "error: $*"; exit 1; }

mkdir -p "$TOOLS"
TOOLS="$(cd "$TOOLS" && pwd -P)"
# Serialise concurrent runs sharing one cache.
if command -v flock >/dev/null 2>&1; then
    exec 9>"$TOOLS/.lock"
    flock 9
fi

NVCC_DIR="$TOOLS/nvcc-$CUDA_PIP_VERSION"
LIBCUDA_DIR="$TOOLS/libcuda"

# ---------------------------------------------------------------- nvcc (pip)
nvcc_ok() {
    [[ -f "$NVCC_DIR/ok" ]] || return 1
    local root
    root="$(cat "$NVCC_DIR/ok")"
    [[ -x "$root/bin/nvcc" ]] && "$root/bin/nvcc" --version >/dev/null 2>&1
}

pick_python() {
    local py
    for py in python3 /usr/bin/python3; do
        if command -v "$py" >/dev/null 2>&1 && "$py" -c 'import venv, ensurepip' >/dev/null 2>&1; then
            echo "$py"
            return 0
        fi
    done
    log "no python3 with venv/ensurepip; installing python3-venv with apt"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq >&2
    apt-get install -y -qq --no-install-recommends python3 python3-venv >&2
    echo /usr/bin/python3
}

install_nvcc() {
    local py root
    log "installing nvcc $CUDA_PIP_VERSION from PyPI into $NVCC_DIR/venv"
    rm -rf "$NVCC_DIR"
    mkdir -p "$NVCC_DIR"
    py="$(pick_python)"
    "$py" -m venv "$NVCC_DIR/venv" >&2
    "$NVCC_DIR/venv/bin/python" -m pip install --quiet --disable-pip-version-check \
        --no-input --only-binary=:all: \
        "nvidia-cuda-nvcc==$CUDA_PIP_VERSION" \
        "nvidia-cuda-crt==$CUDA_PIP_VERSION" \
        "nvidia-nvvm==$CUDA_PIP_VERSION" \
        "nvidia-cuda-runtime==$CUDA_PIP_VERSION" >&2
    local -a found=("$NVCC_DIR"/venv/lib/python3*/site-packages/nvidia/cu*/bin/nvcc)
    [[ -x "${found[0]}" ]] || die "nvcc not found in the pip install under $NVCC_DIR"
    root="$(dirname "$(dirname "${found[0]}")")"
    [[ -f "$root/include/cuda_runtime.h" ]] || die "cuda_runtime.h missing under $root/include"
    [[ -x "$root/nvvm/bin/cicc" ]] || die "cicc missing under $root/nvvm/bin"

    # Smoke test: compile a kernel that includes the runtime header to PTX.
    local t
    t="$(mktemp -d)"
    printf '%s\n' '#include <cuda_runtime.h>' \
        'extern "C" __global__ void k(float* p) { p[threadIdx.x] += 1.0f; }' >"$t/k.cu"
    "$root/bin/nvcc" -ptx -O3 -arch=compute_80 -o "$t/k.ptx" "$t/k.cu" >&2 ||
        die "nvcc smoke test failed (is gcc/g++ installed?)"
    log "nvcc ok: $(grep -m1 '^\.version' "$t/k.ptx") ($root/bin/nvcc)"
    rm -rf "$t"
    echo "$root" >"$NVCC_DIR/ok"
}

# ------------------------------------------------------ libcuda (Debian deb)
libcuda_ok() {
    [[ -f "$LIBCUDA_DIR/ok" && -e "$LIBCUDA_DIR/lib64/libcuda.so" && -e "$LIBCUDA_DIR/lib64/libcuda.so.1" ]]
}

install_libcuda() {
    local codename keyring apt_dir deb real
    log "fetching Debian's libcuda1 into $LIBCUDA_DIR"
    # shellcheck source=/dev/null
    codename="$(. /etc/os-release && echo "${VERSION_CODENAME:-}")"
    [[ -n "$codename" ]] || die "cannot tell the Debian release from /etc/os-release"
    keyring=""
    for k in /usr/share/keyrings/debian-archive-keyring.gpg /usr/share/keyrings/debian-archive-keyring.pgp; do
        [[ -f "$k" ]] && keyring="$k" && break
    done
    [[ -n "$keyring" ]] || die "no Debian archive keyring in /usr/share/keyrings (apt-get install debian-archive-keyring)"

    rm -rf "$LIBCUDA_DIR"
    apt_dir="$TOOLS/apt"
    rm -rf "$apt_dir"
    mkdir -p "$apt_dir/lists/partial" "$apt_dir/cache/archives/partial" "$apt_dir/parts" "$apt_dir/dl"
    {
        echo "deb [signed-by=$keyring] http://deb.debian.org/debian $codename non-free"
        echo "deb [signed-by=$keyring] http://deb.debian.org/debian $codename-updates non-free"
        echo "deb [signed-by=$keyring] http://deb.debian.org/debian-security $codename-security non-free"
    } >"$apt_dir/sources.list"
    local -a opts=(
        -o "Dir::Etc::SourceList=$apt_dir/sources.list"
        -o "Dir::Etc::SourceParts=$apt_dir/parts"
        -o "Dir::State::Lists=$apt_dir/lists"
        -o "Dir::Cache=$apt_dir/cache"
        -o "APT::Sandbox::User=root"
    )
    apt-get "${opts[@]}" -qq update >&2
    (cd "$apt_dir/dl" && apt-get "${opts[@]}" -qq download libcuda1 >&2)
    local -a debs=("$apt_dir"/dl/libcuda1_*.deb)
    deb="${debs[0]}"
    [[ -f "$deb" ]] || die "apt-get download libcuda1 produced no .deb"

    mkdir -p "$LIBCUDA_DIR/lib64"
    dpkg-deb -x "$deb" "$apt_dir/x"
    real="$(find "$apt_dir/x" -name 'libcuda.so.*.*' -type f -print -quit)"
    [[ -f "$real" ]] || die "no libcuda.so.<version> inside $deb"
    cp "$real" "$LIBCUDA_DIR/lib64/"
    ln -sfn "$(basename "$real")" "$LIBCUDA_DIR/lib64/libcuda.so.1"
    ln -sfn libcuda.so.1 "$LIBCUDA_DIR/lib64/libcuda.so"
    rm -rf "$apt_dir"
    log "libcuda ok: $(basename "$deb") -> $LIBCUDA_DIR/lib64"
    basename "$deb" >"$LIBCUDA_DIR/ok"
}

nvcc_ok || install_nvcc
libcuda_ok || install_libcuda

CUDA_ROOT="$(cat "$NVCC_DIR/ok")"

q() { printf '%q' "$1"; }
echo "export NVCC=$(q "$CUDA_ROOT/bin/nvcc")"
echo "export CUDA_PATH=$(q "$CUDA_ROOT")"
echo "export CUDA_LIBRARY_PATH=$(q "$LIBCUDA_DIR")"
if ldconfig -p 2>/dev/null | grep -q 'libcuda\.so\.1 '; then
    log "system libcuda.so.1 found; not putting Debian's on LD_LIBRARY_PATH"
else
    echo "export LD_LIBRARY_PATH=$(q "$LIBCUDA_DIR/lib64")\${LD_LIBRARY_PATH:+:\$LD_LIBRARY_PATH}"
fi
