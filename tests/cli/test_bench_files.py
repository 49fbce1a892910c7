"""``turni bench --only files --quick``: the figures exist, are finite, and the JSON is strict."""

from __future__ import annotations

import json
import math
import subprocess
import sys


def test_bench_files_section_quick(tmp_path):
    res = subprocess.run([sys.executable, "-m", "turni_lab", "bench", "--only", "files", "--quick", "--json",
                          str(tmp_path / "b.json")], capture_output=True, text=True, timeout=300)  # fmt: skip
    assert res.returncode == 0, res.stderr
    figures = json.loads((tmp_path / "b.json").read_text(), parse_constant=lambda c: 1 / 0)
    ratios = {k: v for k, v in figures.items() if k.startswith("files/ratio/")}
    assert set(ratios) == {
        "files/ratio/traces_compressed_over_stored_time", "files/ratio/traces_compressed_over_stored_size",
        "files/ratio/atomic_over_plain_write", "files/ratio/run_chunked_over_single",
    }  # fmt: skip
    assert all(math.isfinite(v) and v > 0 for v in ratios.values())
    assert 0 < figures["files/ratio/traces_compressed_over_stored_size"] < 1  # deflate does shrink them
