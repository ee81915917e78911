"""How fast PyTorch multiplies the update's products on this CPU: a batch chunk through the
first layer (8,192 × 617 times 617 × 256) in float32 and in bfloat16, on both paths.

Each path runs in its own process: native, and portable (`portable.PORTABLE_ENV`: oneDNN and
MKL held to AVX2, as on a CPU without AMX or AVX-512). Best of `--repeats` timings of
`--products` products each, on the update's threads (`torch.get_num_threads()`).

    python benchmarks/bench_matmul.py [--repeats 5] [--products 20] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import torch

from hoic.io_utils import write_json_atomic
from hoic.train.ppo import native_bfloat16_cpu
from portable import PORTABLE_ENV

_ROWS, _INPUTS, _OUTPUTS = 8192, 617, 256


def gflops(dtype: torch.dtype, repeats: int, products: int) -> float:
    """Best GFLOP/s of `products` back-to-back products in `dtype`."""
    generator = torch.Generator().manual_seed(0)
    x = torch.randn(_ROWS, _INPUTS, generator=generator).to(dtype)
    w = torch.randn(_INPUTS, _OUTPUTS, generator=generator).to(dtype)
    x @ w  # warm-up: the kernels are chosen on the first call
    best = float("inf")
    for _ in range(repeats):
        tic = time.perf_counter()
        for _ in range(products):
            x @ w
        best = min(best, time.perf_counter() - tic)
    return 2 * _ROWS * _INPUTS * _OUTPUTS * products / best / 1e9


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--products", type=int, default=20)
    parser.add_argument("--json", type=Path, help="write the results here")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        result = {
            "float32_gflops": gflops(torch.float32, args.repeats, args.products),
            "bfloat16_gflops": gflops(torch.bfloat16, args.repeats, args.products),
            "native_bfloat16": native_bfloat16_cpu(),
            "threads": torch.get_num_threads(),
        }
        print(json.dumps(result))
        return
    results = {}
    for path, extra in (("native", {}), ("portable", PORTABLE_ENV)):
        command = [sys.executable, __file__, "--child", "--repeats", str(args.repeats)]
        command += ["--products", str(args.products)]
        done = subprocess.run(
            command, env={**os.environ, **extra}, capture_output=True, text=True, check=True
        )
        results[path] = json.loads(done.stdout.strip().splitlines()[-1])
        r = results[path]
        speedup = r["bfloat16_gflops"] / r["float32_gflops"]
        print(
            f"{path}: float32 {r['float32_gflops']:.0f} GFLOP/s, bfloat16 "
            f"{r['bfloat16_gflops']:.0f} GFLOP/s ({speedup:.2f} ×; bfloat16 native: "
            f"{r['native_bfloat16']}), {r['threads']} threads"
        )
    if args.json:
        write_json_atomic(args.json, results, indent=2)


if __name__ == "__main__":
    main()
