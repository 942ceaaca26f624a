#!/usr/bin/env bash
# Build what the GPU check's device calls carry: bash benchmarks/gpu_bundle.sh [OUTDIR]   (default .gpu_bundle)
#
# The lent machine has no network, no warp-lang, gmsh or meshio, and takes 64 MiB of files per call (working tree
# plus carried paths). This downloads (here) the wheels of the versions this project runs, installs them into a
# staging folder with pip --target, drops what the check does not use (Warp's tests and examples, gmsh's docs and
# executable), adds the X11/GL libraries that libgmsh.so links against (copied from this machine; the check links
# only the ones the device image lacks), and compresses two files with xz:
#   base.tar.xz   everything but warp.so (Warp's Python code, headers and warp-clang.so; gmsh.py + libgmsh; meshio)
#   warp.so.xz    Warp's native CUDA library (303 MB raw)
# then cuts them into parts OUTDIR/p1, p2, … of at most 64 MiB − (working tree) − 2 MiB each (gpu_bundle.py) and
# prints each part's size and the run-tool arguments of each call. Compressed files are cached in
# ${GPU_BUNDLE_CACHE:-/tmp/warpcrack_gpu_bundle} (xz -9e of warp.so takes 7 minutes on a free core, far more on a
# busy one: build the bundle before the session's device calls, not between them).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
OUTDIR="${1:-.gpu_bundle}"
CACHE="${GPU_BUNDLE_CACHE:-/tmp/warpcrack_gpu_bundle}"
MARGIN=$((2 * 1024 * 1024))
PY="${PYTHON:-$([ -x .venv/bin/python ] && echo .venv/bin/python || echo python3)}"
XZ_BASE=(xz --x86 --lzma2=preset=9 -T1)   # mostly x86 code (warp-clang.so, libgmsh): the x86 filter saves ~5 %
XZ_WARP=(xz -9e -T1)                       # 303 MB → 77.3 MB in 426 s on one core here

git check-ignore -q "$OUTDIR/p1" || { echo "gpu_bundle: $OUTDIR is not ignored by git (it must not travel as part of the working tree); add it to .gitignore" >&2; exit 1; }
version() { "$PY" -c "import importlib.metadata as m; print(m.version('$1'))"; }
WARP_V=$(version warp-lang); GMSH_V=$(version gmsh); MESHIO_V=$(version meshio)
echo "bundle for warp-lang $WARP_V, gmsh $GMSH_V, meshio $MESHIO_V (the versions $PY runs)"

# 1. the wheels, for the device's Python 3.12 on x86-64 (warp-lang and gmsh are py3-none, meshio is pure Python)
mkdir -p "$CACHE/wheels"
python3 -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
    --platform manylinux_2_28_x86_64 --platform manylinux_2_27_x86_64 --platform manylinux_2_24_x86_64 \
    --platform manylinux_2_17_x86_64 --platform manylinux2014_x86_64 --platform manylinux1_x86_64 \
    -d "$CACHE/wheels" "warp-lang==$WARP_V" "gmsh==$GMSH_V" "meshio==$MESHIO_V"
WHEELS=("$CACHE"/wheels/warp_lang-"$WARP_V"-*.whl "$CACHE"/wheels/gmsh-"$GMSH_V"-*.whl "$CACHE"/wheels/meshio-"$MESHIO_V"-*.whl)
ls -l "${WHEELS[@]}" | awk '{printf "  %-70s %6.1f MB\n", $NF, $5 / 1e6}'

# 2. the staging site: installed, pruned, warp.so set apart
KEY=$( (echo recipe-2; sha256sum "${WHEELS[@]}" | cut -d" " -f1) | sha256sum | cut -c1-12)
STAGE="$CACHE/stage-$KEY"
if [ ! -f "$STAGE/.done" ]; then
    rm -rf "$STAGE"; mkdir -p "$STAGE"
    python3 -m pip install -q --no-index --no-deps --no-compile --target "$STAGE/site" "${WHEELS[@]}"
    rm -rf "$STAGE/site/warp/tests" "$STAGE/site/warp/examples" "$STAGE/site/bin" "$STAGE/site/include" "$STAGE/site/share"
    # pip --target keeps no wheel data files: libgmsh goes beside gmsh.py, the first place gmsh.py looks for it
    GMSH_LIB="libgmsh.so.$(echo "$GMSH_V" | cut -d. -f1,2)"
    unzip -q -j -o "$CACHE"/wheels/gmsh-"$GMSH_V"-*.whl "*/data/lib/$GMSH_LIB" -d "$STAGE/site"
    mv "$STAGE/site/warp/bin/warp.so" "$STAGE/warp.so"
    # libgmsh's libraries beyond the C/C++ runtime, by soname, from this machine (where gmsh runs)
    mkdir -p "$STAGE/site/gmsh_deps"
    ldd "$STAGE/site/$GMSH_LIB" | awk '/=> \// {print $1, $3}' |
    while read -r soname path; do
        case "$soname" in
            libc.so*|libm.so*|libpthread.so*|libdl.so*|librt.so*|ld-linux*|libstdc++.so*|libgcc_s.so*|libz.so*) ;;
            *) cp -L "$path" "$STAGE/site/gmsh_deps/$soname" ;;
        esac
    done
    touch "$STAGE/.done"
fi
echo "staging site $STAGE/site: $(du -sm "$STAGE/site" | cut -f1) MB, warp.so $(($(stat -c %s "$STAGE/warp.so") / 1000000)) MB," \
     "gmsh_deps: $(ls "$STAGE/site/gmsh_deps" | tr '\n' ' ')"

# 3. compress (cached; the two run side by side)
compress_base() { [ -f "$STAGE/base.tar.xz" ] || { tar -C "$STAGE/site" -cf - . | "${XZ_BASE[@]}" > "$STAGE/base.tar.xz.tmp" && mv "$STAGE/base.tar.xz.tmp" "$STAGE/base.tar.xz"; }; }
compress_warp() { [ -f "$STAGE/warp.so.xz" ] || { "${XZ_WARP[@]}" -c "$STAGE/warp.so" > "$STAGE/warp.so.xz.tmp" && mv "$STAGE/warp.so.xz.tmp" "$STAGE/warp.so.xz"; }; }
t0=$(date +%s)
compress_base & pid_base=$!
compress_warp & pid_warp=$!
wait $pid_base && wait $pid_warp
echo "compressed in $(( $(date +%s) - t0 )) s: base.tar.xz $(($(stat -c %s "$STAGE/base.tar.xz") / 1000)) kB," \
     "warp.so.xz $(($(stat -c %s "$STAGE/warp.so.xz") / 1000)) kB"

# 4. the parts: each call carries one, beside the working tree
TREE=$("$PY" benchmarks/gpu_bundle.py tree-size)
LIMIT=$((64 * 1024 * 1024 - TREE - MARGIN))
[ "$LIMIT" -ge $((16 * 1024 * 1024)) ] || { echo "gpu_bundle: the working tree ($((TREE / 1024)) KiB) leaves under 16 MiB per call for the bundle; ignore or remove what need not travel" >&2; exit 1; }
CONTENTS="{\"warp-lang\": \"$WARP_V\", \"gmsh\": \"$GMSH_V\", \"meshio\": \"$MESHIO_V\", \"built_from\": \"$(git rev-parse --short HEAD)\"}"
"$PY" benchmarks/gpu_bundle.py split --out "$OUTDIR" --limit "$LIMIT" --contents "$CONTENTS" \
    "$STAGE/base.tar.xz:tar.xz" "$STAGE/warp.so.xz:xz:warp/bin/warp.so"
TOTAL=$(du -cb "$OUTDIR"/p*/* | tail -1 | cut -f1)
echo "working tree $((TREE / 1024)) KiB; bundle $OUTDIR: $((TOTAL / 1024)) KiB in $(ls -d "$OUTDIR"/p* | wc -l) parts;" \
     "largest call $(( (TREE + $(du -sb "$OUTDIR"/p* | sort -n | tail -1 | cut -f1)) / 1024 )) KiB of the 65536 KiB limit"
echo "the device calls, in order (make each as soon as the last returns: the machine stays warm 30 s):"
"$PY" benchmarks/gpu_bundle.py calls --bundle "$OUTDIR"
