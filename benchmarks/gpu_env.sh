# Sourced (from the repository root) by gpu_stage.sh and gpu_check.sh: the environment the bundle's packages run
# in on the device machine. WORK (default .gpu_cache) is an ignored folder of the working tree, so on a warm
# machine it outlives the call: the unpacked site, the linked libraries and Warp's kernel cache stay for the next.
WORK="${WORK:-.gpu_cache}"
GPU_SITE="$PWD/$WORK/site"
export PYTHONPATH="$GPU_SITE:$PWD${PYTHONPATH:+:$PYTHONPATH}"
export LD_LIBRARY_PATH="$PWD/$WORK/ld${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
export WARP_CACHE_PATH="${GPU_WARP_CACHE:-$PWD/$WORK/warp-cache}"
export PYTHONUNBUFFERED=1 MPLBACKEND=Agg

# Link into $WORK/ld the bundled libraries libgmsh needs that this machine lacks (GPU_BUNDLED_LIBS=all: every one,
# which the dry run uses to prove the bundled set is complete).
gpu_link_libs() {
    mkdir -p "$WORK/ld"
    rm -f "$WORK"/ld/*
    [ -d "$GPU_SITE/gmsh_deps" ] || return 0
    local known
    known=$( (ldconfig -p 2>/dev/null || /sbin/ldconfig -p 2>/dev/null) | awk 'NR > 1 {print $1}')
    for f in "$GPU_SITE"/gmsh_deps/*; do
        local n; n=$(basename "$f")
        if [ "${GPU_BUNDLED_LIBS:-missing}" = all ] || ! grep -qx "$n" <<<"$known"; then ln -s "$f" "$WORK/ld/$n"; fi
    done
    echo "bundled libraries linked for libgmsh: $(ls "$WORK/ld" | tr '\n' ' ')"
}

# The project's layout as its wheel installs it (kernels/ as warpcrack.kernels), in place: an ignored link
# warpcrack/kernels -> ../kernels, with the repository root on PYTHONPATH (the device has no editable install).
gpu_install_project() {
    [ -e warpcrack/kernels ] || ln -s ../kernels warpcrack/kernels
}
