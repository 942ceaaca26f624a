#!/usr/bin/env bash
# Dry run of the GPU check on this machine (no GPU): bash benchmarks/gpu_dry_run.sh [--full] [DIR]
#
# Does here what the device calls will do there, as far as a machine without a GPU can:
#   1. builds the bundle (benchmarks/gpu_bundle.sh; cached) and checks that each call (working tree + its part)
#      is under the device tool's 64 MiB;
#   2. copies the working tree as the tool sends it (tracked files, untracked files git does not ignore) to DIR
#      (default /tmp/warpcrack_gpu_dry) and makes a clean Python: a fresh venv without system site-packages, given
#      only the packages the device image holds (numpy, scipy, pytest, …: linked from this machine's Python), so
#      that warp, gmsh and meshio can come from nowhere but the bundle;
#   3. makes the calls in order, each without network (unshare -n), carrying its part into the copy: the stage
#      calls, then the check with --device cpu --quick (--full: at the GPU sizes), with every bundled library
#      linked for libgmsh (GPU_BUNDLED_LIBS=all) to show the bundled set is complete;
#   4. checks what each call leaves under $OUT against the tool's limits (8 files, 16 MiB each, 2 folders deep).
# Prints PASS or FAIL per point and the wall time of each call; the log is DIR.log. Exit 0 when all pass.
set -uo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
QUICK=--quick
[ "${1:-}" = --full ] && { QUICK=; shift; }
DRY="${1:-/tmp/warpcrack_gpu_dry}"
BUNDLE=.gpu_bundle
PY="${PYTHON:-$([ -x .venv/bin/python ] && echo .venv/bin/python || echo python3)}"
FAILS=0
verdict() { if [ "$1" -eq 0 ]; then echo "PASS  $2"; else echo "FAIL  $2"; FAILS=$((FAILS + 1)); fi; }

dry() {
    local t_all; t_all=$(date +%s)
    echo "== 1. bundle"
    bash benchmarks/gpu_bundle.sh "$BUNDLE" || { verdict 1 "the bundle builds"; return; }
    local tree; tree=$("$PY" benchmarks/gpu_bundle.py tree-size)
    local ok=0 k
    for d in "$BUNDLE"/p*; do
        local call=$((tree + $(du -sb "$d" | cut -f1)))
        echo "  call with $d: $((call / 1024)) KiB (limit 65536 KiB)"
        [ "$call" -le $((64 * 1024 * 1024)) ] || ok=1
    done
    verdict $ok "every call (working tree $((tree / 1024)) KiB + one part) is under 64 MiB"

    echo "== 2. the working tree as sent, and a clean Python"
    rm -rf "$DRY"; mkdir -p "$DRY/repo"
    { git ls-files -z; git ls-files -z --others --exclude-standard; } | tar --null -T - -cf - | tar -C "$DRY/repo" -xf -
    [ -d shared ] && cp -r shared "$DRY/repo/"
    python3 -m venv "$DRY/venv"
    # the device image's packages (KINDS.md) that the project uses, linked from this machine's Python
    python3 - "$DRY/image" <<'EOF'
import importlib.metadata as md, os, sys
dest = sys.argv[1]
os.makedirs(dest)
image = ["numpy", "scipy", "matplotlib", "contourpy", "cycler", "fonttools", "kiwisolver", "packaging", "pillow",
         "pyparsing", "python-dateutil", "six", "pytest", "iniconfig", "pluggy", "pytest-xdist", "execnet",
         "hypothesis", "attrs", "sortedcontainers", "rich", "markdown-it-py", "mdurl", "pygments", "tqdm", "imageio"]
for name in image:
    dist = md.distribution(name)
    tops = {str(f).split("/")[0] for f in dist.files or []}
    base = str(dist.locate_file(""))
    for top in sorted(tops):
        src = os.path.join(base, top)
        if top.startswith("..") or top == "__pycache__" or not os.path.exists(src):
            continue
        if not os.path.lexists(os.path.join(dest, top)):
            os.symlink(src, os.path.join(dest, top))
print(f"  image stand-in: {len(os.listdir(dest))} entries from {len(image)} distributions")
EOF
    local sp; sp=$("$DRY/venv/bin/python" -c "import sysconfig; print(sysconfig.get_paths()['purelib'])")
    echo "$DRY/image" > "$sp/device_image.pth"
    export PATH="$DRY/venv/bin:$PATH"
    (cd "$DRY/repo" && python3 -c "import sys; print('  clean python:', sys.executable, sys.version.split()[0])
missing = []
for m in ('warp', 'gmsh', 'meshio', 'pyvista'):
    try:
        __import__(m); missing.append(m)
    except ImportError:
        pass
sys.exit(f'  not clean: {missing} import before the bundle is installed' if missing else 0)")
    verdict $? "the clean Python has none of warp, gmsh, meshio, pyvista"

    echo "== 3. the calls, without network"
    local NET=(unshare -n)
    unshare -n true 2>/dev/null || { NET=(); echo "  (unshare -n is not available here: the calls run with the network)"; }
    local n=0
    while read -r line; do
        n=$((n + 1))
        local json=${line#call *: }
        local cmd carry
        cmd=$(python3 -c "import json, sys; print(json.loads(sys.argv[1])['command'])" "$json")
        carry=$(python3 -c "import json, sys; print(json.loads(sys.argv[1])['carry'][0])" "$json")
        case "$cmd" in *gpu_check.sh*) cmd="$cmd --device cpu $QUICK" ;; esac
        mkdir -p "$DRY/repo/$(dirname "$carry")"; rm -rf "$DRY/repo/$carry"; cp -r "$carry" "$DRY/repo/$carry"
        local out="$DRY/out$n"; mkdir -p "$out"
        echo "-- call $n: carry $carry; $cmd"
        local t0 rc; t0=$(date +%s)
        (cd "$DRY/repo" && OUT="$out" GPU_BUNDLED_LIBS=all "${NET[@]}" bash -c "$cmd" > "$DRY/call$n.txt" 2>&1); rc=$?
        tail -n 40 "$DRY/call$n.txt" | sed 's/^/   | /'
        local want=3; case "$cmd" in *gpu_check.sh*) want=0 ;; esac
        [ "$rc" -eq "$want" ]; verdict $? "call $n returns $want (rc $rc) in $(( $(date +%s) - t0 )) s"
        python3 - "$out" <<'EOF'
import os, re, sys
out = sys.argv[1]
files = [os.path.relpath(os.path.join(d, f), out) for d, _, fs in os.walk(out) for f in fs]
bad = [f for f in files if f.count("/") > 2 or not all(re.fullmatch(r"[A-Za-z0-9._-]+", p) for p in f.split("/"))
       or os.path.getsize(os.path.join(out, f)) > 16 << 20]
total = sum(os.path.getsize(os.path.join(out, f)) for f in files)
print(f"  $OUT: {sorted(files)} ({total / 1024:.0f} KiB)")
sys.exit(1 if bad or len(files) > 8 or total > 64 << 20 else 0)
EOF
        verdict $? "call $n's \$OUT fits what comes back (≤ 8 files, ≤ 16 MiB each, ≤ 2 folders deep)"
    done < <("$PY" benchmarks/gpu_bundle.py calls --bundle "$BUNDLE")

    echo "== 4. the bundled libraries cover libgmsh"
    local lib; lib=$(ls "$DRY"/repo/.gpu_cache/site/libgmsh.so.* 2>/dev/null | head -1)
    if [ -n "$lib" ]; then
        local outside
        outside=$(cd "$DRY/repo" && LD_LIBRARY_PATH=.gpu_cache/ld ldd "$lib" | awk '/=> \// {print $1, $3}' |
            grep -v "\.gpu_cache/ld/" | grep -Ev "^(libc|libm|libpthread|libdl|librt|ld-linux|libstdc\+\+|libgcc_s|libz)\.so")
        echo "  resolved outside the bundle: ${outside:-none beyond the C/C++ runtime and zlib}"
        [ -z "$outside" ]; verdict $? "libgmsh needs nothing but the bundle and the C/C++ runtime"
    else
        verdict 1 "libgmsh was installed"
    fi
    grep -q "ok   warp" "$DRY"/call*.txt; verdict $? "warp imports from the bundle (probe)"
    grep -q "ok   gmsh .*initialize/finalize ran" "$DRY"/call*.txt; verdict $? "gmsh runs from the bundle (probe)"
    echo "== dry run: $FAILS failed, $(( $(date +%s) - t_all )) s; calls' output in $DRY/call*.txt, \$OUT in $DRY/out*"
}
mkdir -p "$DRY"
dry 2>&1 | tee "$DRY.log"
[ "$(grep -c '^FAIL' "$DRY.log")" -eq 0 ]
