#!/usr/bin/env python3
"""The coverage pass on this machine's roofline (issue 17).

Counts the floating-point operations per direction bin of each kernel of the pass in the
AVX-512 clones the build made (objdump of coverage.cpp.o: the kernel's innermost loop with the most
flops, each arithmetic instruction weighted by its lanes, a multiply-add as two), multiplies them by the bins
each kernel swept in one step (`stealthcov bench --json`, "bins_per_step"), and divides by the
pass's median time: achieved GFLOP/s, against the peak and the memory bandwidth that
`bench_step --benchmark_filter='Peak|Memory' --benchmark_format=json` measured (medians
where it ran repetitions).

Counted as flops: add, sub, mul, div, sqrt, min, max (one per lane) and fused multiply-add or
-subtract (two per lane), as hardware flop counters count them; compares, blends, sign flips,
conversions and the integer steps of the exponential's 2^n are not. An exponential is recognised
by its 2^n shift into the exponent field (52 bits for a double, 23 for a float).

Given several rounds (the k-th file of each option from the same round), each round's cases are
set against that round's peaks, and the tables show the medians over the rounds with their ranges;
the figure shows the medians.

  python3 scripts/roofline.py --bench bench.json... --peaks peaks.json...
                              [--float-bench bench_float.json...]
                              [--object coverage.cpp.o] [--svg docs/roofline.svg]
"""
import argparse
import json
import math
import statistics
import re
import subprocess
import sys

DEFAULT_OBJECT = "build/src/core/CMakeFiles/stealthcov_core.dir/coverage.cpp.o"
CLONE = "[clone .arch_x86_64_v4]"
NAMESPACE = "stealthcov::core::(anonymous namespace)::"

# The kernel each count of bins_per_step runs, by the cell_pass of the benchmark's rule (the best
# observer, φ's decay in its small-step polynomial) in double or float lanes.
KERNELS = {
    "cell_pass_double": "void " + NAMESPACE + "cell_pass<double, true, true>(",
    "cell_pass_float": "void " + NAMESPACE + "cell_pass<float, true, true>(",
    "fold_viewers": "void " + NAMESPACE + "fold_viewers<false>(",
    "owner_sums": NAMESPACE + "owner_sums(",
    "owner_cells": NAMESPACE + "owner_cells(",
}

FMA = re.compile(r"^vf(n?)m(add|sub)(sub|add)?(132|213|231)(pd|ps|sd|ss)$")
ARITHMETIC = re.compile(r"^v(add|sub|mul|div|sqrt|min|max)(pd|ps|sd|ss)$")
REGISTER_BYTES = {"x": 16, "y": 32, "z": 64}
LINE = re.compile(r"^\s*([0-9a-f]+):\s+(\S+)\s*(.*)$")
INDEXED = re.compile(r"\(%(\w+)?,%(\w+),(\d)\)")


def fail(message):
    sys.exit("roofline.py: " + message)


def disassemble(path):
    """{demangled function name: [(address, mnemonic, operands)]} for the v4 clones."""
    try:
        text = subprocess.run(["objdump", "-d", "-C", "--no-show-raw-insn", path], check=True,
                              capture_output=True, text=True).stdout
    except (OSError, subprocess.CalledProcessError) as error:
        fail(f"cannot disassemble {path}: {error}")
    functions, current = {}, None
    for line in text.splitlines():
        header = re.match(r"^[0-9a-f]+ <(.*)>:$", line)
        if header:
            current = header.group(1) if header.group(1).endswith(CLONE) else None
            if current:
                functions[current] = []
            continue
        match = LINE.match(line)
        if current and match:
            functions[current].append((int(match.group(1), 16), match.group(2), match.group(3)))
    return functions


def lanes(mnemonic, operands):
    suffix = mnemonic[-2:]
    if suffix in ("sd", "ss"):
        return 1
    register = re.search(r"%([xyz])mm\d+", operands)
    if not register:
        return 0
    return REGISTER_BYTES[register.group(1)] // (8 if suffix == "pd" else 4)


def flops(mnemonic, operands):
    if FMA.match(mnemonic):
        return 2 * lanes(mnemonic, operands)
    if ARITHMETIC.match(mnemonic):
        return lanes(mnemonic, operands)
    return 0


def exponentials(mnemonic, operands):
    """2^n lanes an instruction assembles: a shift by 52 of 64-bit lanes or by 23 of 32-bit ones."""
    shift = {"vpsllq": "$0x34,", "vpslld": "$0x17,"}.get(mnemonic)
    if not shift or not operands.startswith(shift):
        return 0
    register = re.search(r"%([xyz])mm\d+", operands)
    return REGISTER_BYTES[register.group(1)] // (8 if mnemonic == "vpsllq" else 4)


def element_bytes(mnemonic):
    """Bytes per element of an instruction's memory operand: a conversion's is its source."""
    conversion = re.match(r"^vcvtt?(pd|ps|sd|ss)2", mnemonic)
    if conversion:
        return 8 if conversion.group(1) in ("pd", "sd") else 4
    if mnemonic.endswith(("pd", "sd")) or (mnemonic.startswith("vp") and mnemonic.endswith("q")):
        return 8
    if mnemonic.endswith(("ps", "ss")) or (mnemonic.startswith("vp") and mnemonic.endswith("d")):
        return 4
    return None


def loops(code):
    """The innermost loops: backward jumps whose range holds no other backward jump's."""
    found = []
    for index, (address, mnemonic, operands) in enumerate(code):
        target = re.match(r"^([0-9a-f]+) <", operands)
        if mnemonic.startswith("j") and target and int(target.group(1), 16) < address:
            start = next(i for i, (a, _, _) in enumerate(code) if a == int(target.group(1), 16))
            found.append((start, index))
    innermost = [(start, end) for start, end in found
                 if not any(start <= s and e <= end and (s, e) != (start, end) for s, e in found)]
    return [{"start": code[start][0], "end": code[end][0], "body": code[start:end + 1]}
            for start, end in innermost]


def full_register(name):
    """rax for eax or ax, r8 for r8d: the counter's compare may use the 32-bit name."""
    name = re.sub(r"^r(\d+)[dwb]$", r"r\1", name)
    return "r" + name[1:] if re.match(r"^e(ax|bx|cx|dx|si|di|bp|sp)$", name) else name


def bins_per_iteration(body):
    """Bins one iteration advances: the counter's step, scaled by how it indexes the arrays; None
    where the counter indexes no array (the fold's loop over the viewers: 8 bins of one viewer)."""
    compare = next((operands for _, mnemonic, operands in reversed(body) if mnemonic == "cmp"), "")
    for register in {full_register(r) for r in re.findall(r"%(\w+)", compare)}:
        step = None
        for _, mnemonic, operands in body:
            add = re.match(r"^\$0x([0-9a-f]+),%(\w+)$", operands)
            if not add or full_register(add.group(2)) != register:
                continue
            if mnemonic == "add":
                step = int(add.group(1), 16)
            elif mnemonic == "sub" and add.group(1).startswith("ffffffff"):
                step = (1 << 64) - int(add.group(1), 16)
        if step is None:
            continue
        counts = set()
        for _, mnemonic, operands in body:
            for _, index, scale in INDEXED.findall(operands):
                size = element_bytes(mnemonic)
                if full_register(index) == register and size:
                    counts.add(step * int(scale) // size)
        if len(counts) > 1:
            fail(f"the loop's arrays disagree on its bins per iteration: {sorted(counts)}")
        if counts:
            return counts.pop()
    return None


def kernel_counts(functions):
    """Flops and exponentials per bin of each kernel's main loop: its innermost loop with the most
    flops (the vectorised one; its remainder loops run the same arithmetic on fewer lanes)."""
    counts = {}
    for kernel, prefix in KERNELS.items():
        matches = [name for name in functions if name.startswith(prefix)]
        if len(matches) != 1:
            fail(f"{len(matches)} AVX-512 clones of {kernel} in the object (expected 1): "
                 "is it a Release build on x86-64?")
        candidates = []
        for loop in loops(functions[matches[0]]):
            work = sum(flops(m, o) for _, m, o in loop["body"])
            exps = sum(exponentials(m, o) for _, m, o in loop["body"])
            # A loop whose counter indexes no array (the fold's, over the viewers) sweeps one
            # viewer over the lanes of its widest vector.
            bins = bins_per_iteration(loop["body"]) or max(lanes(m, o) for _, m, o in loop["body"])
            candidates.append((work, loop, bins, exps))
        work, loop, bins, exps = max(candidates, key=lambda c: c[0], default=(0, None, 0, 0))
        if work == 0 or bins == 0:
            fail(f"no vectorised loop with flops in the AVX-512 clone of {kernel}")
        counts[kernel] = {"loop": f"{loop['start']:x}-{loop['end']:x}", "bins_per_iteration": bins,
                          "instructions": len(loop["body"]), "flops_per_bin": work / bins,
                          "exps_per_bin": exps / bins}
    return counts


def benchmark_rate(peaks, benchmark, threads, counter):
    """The median of repetitions where the file has one, else the single run."""
    name = f"{benchmark}/real_time/threads:{threads}"
    entries = {entry["name"]: entry for entry in peaks.get("benchmarks", [])}
    for candidate in (name + "_median", name):
        if candidate in entries:
            return entries[candidate][counter]
    fail(f"no {name} in the peaks file")


def cases(bench, counts, cell_pass, peak, peak_float):
    """Each case's flops per step, achieved GFLOP/s, and its floor: the time its arithmetic takes
    at the peak (the cell pass's flops at the float peak where it runs in float, the rest at the
    double one); the share of peak is floor / time."""
    rows = []
    in_float = cell_pass.endswith("float")
    for case in bench["cases"]:
        bins = case.get("bins_per_step")
        if bins is None:
            fail(f"case {case['name']} has no bins_per_step: a bench of this build is needed")
        cell = bins["passed"] * counts[cell_pass]["flops_per_bin"]
        rest = (bins["folded"] * counts["fold_viewers"]["flops_per_bin"] +
                bins["summed"] * counts["owner_sums"]["flops_per_bin"] +
                bins["counted"] * counts["owner_cells"]["flops_per_bin"])
        per_step = cell + rest
        seconds = case["phases_ms"]["coverage_pass"] * 1e-3
        floor = (cell / (peak_float if in_float else peak) + rest / peak) * 1e-9
        rows.append({"name": case["name"] + (" float" if in_float else ""), "m": case["m"],
                     "threads": case["threads"], "pass_ms": seconds * 1e3, "floor_ms": floor * 1e3,
                     "of_peak": floor / seconds, "flops_per_cell": per_step / case["m"],
                     "gflops": per_step / seconds * 1e-9, "flops_per_byte": per_step / (8.0 * case["m"]),
                     "exps_per_cell": bins["passed"] * counts[cell_pass]["exps_per_bin"] / case["m"]})
    return rows


def write_svg(path, rows, peak, peak_float, bandwidth):
    width, height, left, right, top, bottom = 640, 420, 70, 20, 30, 50
    x_lo, x_hi, y_lo, y_hi = 0.1, 1000.0, 1.0, 1000.0

    def x(v):
        return left + (math.log10(v) - math.log10(x_lo)) / (math.log10(x_hi) - math.log10(x_lo)) * (width - left - right)

    def y(v):
        return height - bottom - (math.log10(v) - math.log10(y_lo)) / (math.log10(y_hi) - math.log10(y_lo)) * (height - top - bottom)

    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
           'font-family="sans-serif" font-size="12">',
           f'<rect width="{width}" height="{height}" fill="white"/>',
           f'<text x="{width / 2}" y="18" text-anchor="middle">The coverage pass on this machine\'s '
           'roofline (2 threads)</text>']
    for decade in range(-1, 4):
        v = 10.0 ** decade
        out.append(f'<line x1="{x(v):.1f}" y1="{y(y_lo):.1f}" x2="{x(v):.1f}" y2="{y(y_hi):.1f}" stroke="#ddd"/>')
        out.append(f'<text x="{x(v):.1f}" y="{height - bottom + 16}" text-anchor="middle">{v:g}</text>')
    for decade in range(0, 4):
        v = 10.0 ** decade
        out.append(f'<line x1="{x(x_lo):.1f}" y1="{y(v):.1f}" x2="{x(x_hi):.1f}" y2="{y(v):.1f}" stroke="#ddd"/>')
        out.append(f'<text x="{left - 6}" y="{y(v) + 4:.1f}" text-anchor="end">{v:g}</text>')
    out.append(f'<text x="{width / 2}" y="{height - 12}" text-anchor="middle">flops per byte of φ '
               'read and written (8 bytes a cell)</text>')
    out.append(f'<text x="16" y="{height / 2}" text-anchor="middle" transform="rotate(-90 16 '
               f'{height / 2})">GFLOP/s</text>')
    for roof, label, dash in ((peak, f"double peak {peak:.0f}", ""), (peak_float, f"float peak {peak_float:.0f}", "6,4")):
        ridge = roof / bandwidth
        out.append(f'<polyline fill="none" stroke="#333" stroke-width="2" stroke-dasharray="{dash}" points="'
                   f'{x(x_lo):.1f},{y(x_lo * bandwidth):.1f} {x(ridge):.1f},{y(roof):.1f} {x(x_hi):.1f},{y(roof):.1f}"/>')
        out.append(f'<text x="{x(x_hi) - 4:.1f}" y="{y(roof) - 5:.1f}" text-anchor="end">{label} GFLOP/s</text>')
    out.append(f'<text x="{x(0.15):.1f}" y="{y(0.15 * bandwidth) - 8:.1f}" '
               f'transform="rotate(-33 {x(0.15):.1f} {y(0.15 * bandwidth) - 8:.1f})">{bandwidth:.0f} GB/s</text>')
    colours = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd"]
    legend_x, legend_y = x(1.5), y(22.0)
    for k, row in enumerate(rows):
        colour = colours[k % len(colours)]
        out.append(f'<circle cx="{x(row["flops_per_byte"]):.1f}" cy="{y(row["gflops"]):.1f}" r="5" '
                   f'fill="{colour}" fill-opacity="0.8"/>')
        out.append(f'<circle cx="{legend_x:.1f}" cy="{legend_y + 18 * k - 4:.1f}" r="5" fill="{colour}"/>')
        out.append(f'<text x="{legend_x + 10:.1f}" y="{legend_y + 18 * k:.1f}">{row["name"]}: '
                   f'{row["pass_ms"]:.2f} ms, {row["gflops"]:.0f} GFLOP/s, '
                   f'{100 * row["of_peak"]:.0f} % of peak</text>')
    out.append("</svg>")
    with open(path, "w", encoding="utf-8") as file:
        file.write("\n".join(out) + "\n")


def spread(values):
    """The median and the range of one figure over the rounds."""
    return statistics.median(values), min(values), max(values)


def over_rounds(rounds):
    """Per case, in the first round's order: each figure's median and range over the rounds."""
    names = [row["name"] for row in rounds[0]]
    if any([row["name"] for row in rows] != names for rows in rounds):
        fail("the rounds hold different cases")
    return [{key: spread([rows[k][key] for rows in rounds]) if isinstance(rounds[0][k][key], float)
             else rounds[0][k][key] for key in rounds[0][k]} for k in range(len(names))]


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--bench", required=True, nargs="+", help="stealthcov bench --json output, a file per round")
    parser.add_argument("--float-bench", nargs="+", default=[], help="the same with --float-lanes")
    parser.add_argument("--peaks", required=True, nargs="+",
                        help="bench_step --benchmark_format=json output with Peak and Memory, a file per round")
    parser.add_argument("--object", default=DEFAULT_OBJECT)
    parser.add_argument("--svg", help="write the roofline figure here")
    args = parser.parse_args()
    if len(args.peaks) != len(args.bench) or args.float_bench and len(args.float_bench) != len(args.bench):
        fail(f"{len(args.bench)} --bench rounds, {len(args.float_bench)} --float-bench and {len(args.peaks)} "
             "--peaks: give one file of each per round")

    def load(path):
        try:
            with open(path, encoding="utf-8") as file:
                return json.load(file)
        except (OSError, json.JSONDecodeError) as error:
            fail(f"cannot read {path}: {error}")

    counts = kernel_counts(disassemble(args.object))
    print("kernel            loop            bins/iter  instructions  flops/bin  exps/bin")
    for kernel, c in counts.items():
        print(f"{kernel:17s} {c['loop']:15s} {c['bins_per_iteration']:9d} {c['instructions']:13d} "
              f"{c['flops_per_bin']:10.2f} {c['exps_per_bin']:9.2f}")

    roofs, rounds = [], []
    for k, bench_path in enumerate(args.bench):
        bench = load(bench_path)
        peaks = load(args.peaks[k])
        if not bench.get("cases"):
            fail(f"{bench_path} has no cases")
        threads = bench["cases"][0]["threads"]
        peak = benchmark_rate(peaks, "BM_PeakMultiplyAdd<double>", threads, "GFLOP/s")
        peak_float = benchmark_rate(peaks, "BM_PeakMultiplyAdd<float>", threads, "GFLOP/s")
        bandwidth = benchmark_rate(peaks, "BM_MemoryReadWrite", threads, "GB/s")
        roofs.append({"peak": peak, "peak_float": peak_float, "bandwidth": bandwidth, "ridge": peak / bandwidth})
        rows = cases(bench, counts, "cell_pass_double", peak, peak_float)
        if args.float_bench:
            rows += cases(load(args.float_bench[k]), counts, "cell_pass_float", peak, peak_float)
        rounds.append(rows)
    roof = {key: spread([r[key] for r in roofs]) for key in roofs[0]}
    rows = over_rounds(rounds)

    def figure(value, digits):
        median, low, high = value
        return f"{median:.{digits}f}" if len(rounds) == 1 else f"{median:.{digits}f} ({low:.{digits}f}-{high:.{digits}f})"

    print(f"\n{len(rounds)} round(s), {threads} threads: peak {figure(roof['peak'], 1)} GFLOP/s double, "
          f"{figure(roof['peak_float'], 1)} float; bandwidth {figure(roof['bandwidth'], 1)} GB/s; "
          f"ridge {figure(roof['ridge'], 2)} flops per byte")
    print("case | m | pass ms | floor ms | flops/cell | exps/cell | flops/byte | GFLOP/s | of peak %")
    for row in rows:
        share = tuple(100 * v for v in row["of_peak"])
        print(f"{row['name']} | {row['m']} | {figure(row['pass_ms'], 2)} | {figure(row['floor_ms'], 2)} | "
              f"{figure(row['flops_per_cell'], 1)} | {figure(row['exps_per_cell'], 2)} | "
              f"{figure(row['flops_per_byte'], 1)} | {figure(row['gflops'], 1)} | {figure(share, 1)}")
    if args.svg:
        medians = [{key: value[0] if isinstance(value, tuple) else value for key, value in row.items()} for row in rows]
        write_svg(args.svg, medians, roof["peak"][0], roof["peak_float"][0], roof["bandwidth"][0])


if __name__ == "__main__":
    main()
