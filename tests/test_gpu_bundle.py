"""The GPU check's bundle machinery, cheaply: the scripts parse, parts split and join (and refuse a corrupt chunk),
the calls come out in order, the bundle folders stay out of the working tree, and the summary computes the ratios.
The full dry run (the real bundle, a clean Python, no network) is benchmarks/gpu_dry_run.sh: minutes, not here."""

import io
import json
import lzma
import os
import subprocess
import sys
import tarfile

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "benchmarks"))

import gpu_bundle  # noqa: E402
import gpu_summary  # noqa: E402

SCRIPTS = ["gpu_bundle.sh", "gpu_stage.sh", "gpu_check.sh", "gpu_env.sh", "gpu_dry_run.sh"]


@pytest.mark.parametrize("script", SCRIPTS)
def test_script_parses(script):
    proc = subprocess.run(["bash", "-n", os.path.join(ROOT, "benchmarks", script)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


def _files(tmp_path):
    """A tar.xz holding a package and an .xz holding a 'library', of incompressible bytes (so they need parts)."""
    payload = os.urandom(5000)
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w:xz") as tar:
        info = tarfile.TarInfo("pkg/__init__.py")
        info.size = len(payload)
        tar.addfile(info, io.BytesIO(payload))
    (tmp_path / "base.tar.xz").write_bytes(buf.getvalue())
    lib = os.urandom(7000)
    (tmp_path / "lib.so.xz").write_bytes(lzma.compress(lib))
    files = [{"path": str(tmp_path / "base.tar.xz"), "name": "base.tar.xz", "kind": "tar.xz"},
             {"path": str(tmp_path / "lib.so.xz"), "name": "lib.so.xz", "kind": "xz", "target": "pkg/bin/lib.so"}]
    return files, payload, lib


def test_split_and_unpack_in_stages(tmp_path, capsys):
    files, payload, lib = _files(tmp_path)
    bundle, work = tmp_path / "bundle", tmp_path / "work"
    small = 4096  # the real limit is ~62 MiB; 4 KiB parts make the same cuts on small files
    m = gpu_bundle.split(files, str(bundle), small, {"test": "1"})
    total = sum(os.path.getsize(f["path"]) for f in files)
    assert m["parts"] == -(-total // small) >= 3  # ~12 kB of incompressible data in 4 KiB parts, filled in order
    base_done = max(c["part"] for c in m["files"][0]["chunks"])
    assert base_done < m["parts"]
    for k in range(1, m["parts"] + 1):
        assert gpu_bundle.part_bytes(str(bundle), k) <= small + 8192  # the chunks, plus the manifest copy
        assert (bundle / f"p{k}" / "manifest.json").is_file()
    # on the device, the parts arrive one call at a time: move them aside and bring them back in order
    held = tmp_path / "held"
    held.mkdir()
    for k in range(1, m["parts"] + 1):
        os.rename(bundle / f"p{k}", held / f"p{k}")
    site = work / "site"
    for k in range(1, m["parts"] + 1):
        os.rename(held / f"p{k}", bundle / f"p{k}")
        rc = gpu_bundle.unpack(str(bundle), str(work))
        assert rc == (0 if k == m["parts"] else 3)
        assert (site / "pkg" / "__init__.py").exists() == (k >= base_done)  # installed once all its chunks are here
        if k == base_done:
            assert (site / "pkg" / "__init__.py").read_bytes() == payload
            assert not (site / "pkg" / "bin" / "lib.so").exists()
    assert (site / "pkg" / "bin" / "lib.so").read_bytes() == lib
    assert "bundle complete" in capsys.readouterr().out
    assert gpu_bundle.unpack(str(bundle), str(work)) == 0  # a second call finds it installed


def test_a_corrupt_chunk_is_refused(tmp_path):
    files, _, _ = _files(tmp_path)
    bundle, work = tmp_path / "bundle", tmp_path / "work"
    m = gpu_bundle.split(files, str(bundle), 1 << 20, {})
    assert m["parts"] == 1
    chunk = bundle / "p1" / m["files"][1]["chunks"][0]["name"]
    data = bytearray(chunk.read_bytes())
    data[100] ^= 0xFF
    chunk.write_bytes(bytes(data))
    assert gpu_bundle.unpack(str(bundle), str(work)) == 3  # lib.so.xz waits for a good copy of part 1
    assert not (work / "site" / "pkg" / "bin" / "lib.so").exists()


def test_calls_carry_one_part_each_and_end_with_the_check(tmp_path):
    files, _, _ = _files(tmp_path)
    bundle = tmp_path / "b"
    m = gpu_bundle.split(files, str(bundle), 8192, {})
    calls = gpu_bundle.calls(str(bundle))
    assert len(calls) == m["parts"] == 2
    assert [c["carry"] for c in calls] == [[f"{bundle}/p1"], [f"{bundle}/p2"]]
    assert "gpu_stage.sh" in calls[0]["command"] and "gpu_check.sh" in calls[-1]["command"]
    assert all(c["timeout_s"] <= 600 for c in calls)
    assert calls[-1]["timeout_s"] >= 480 + 30  # the check's own budget, and room to unpack


def test_bundle_folders_are_ignored_and_left_out_of_the_tree():
    for path in (".gpu_bundle/p1/manifest.json", ".gpu_cache/site/warp/__init__.py", "warpcrack/kernels"):
        assert subprocess.run(["git", "-C", ROOT, "check-ignore", "-q", path]).returncode == 0, path
    files = gpu_bundle.tree_files(ROOT)
    assert "benchmarks/gpu_check.sh" in files
    assert not any(f.startswith((".gpu_bundle/", ".gpu_cache/", ".venv/")) for f in files)


def test_summary_ratios(tmp_path):
    def rec(device, n, rate, base=None):
        return {"element": "hex8r", "label": "beam", "elements": n, "device": device, "element_updates_per_s": rate,
                "graph_element_updates_per_s": 2 * rate, "baseline_element_updates_per_s": base, "step_s": n / rate}

    (tmp_path / "throughput_cuda.json").write_text(json.dumps({"records": [rec("cuda:0", 10**6, 4e9)]}))
    (tmp_path / "throughput_cpu_1e6.json").write_text(json.dumps({"records": [rec("cpu", 10**6, 2e7, 8e6)]}))
    (tmp_path / "steps.tsv").write_text("step\trc\twall_s\nthroughput_cuda\t0\t12.5\n")
    assert gpu_summary.main([str(tmp_path)]) == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    row = s["throughput"][0]
    assert row["cuda_over_cpu"] == pytest.approx(200.0) and row["cuda_over_scipy"] == pytest.approx(500.0)
    assert s["steps"]["throughput_cuda"] == {"rc": "0", "wall_s": 12.5}
