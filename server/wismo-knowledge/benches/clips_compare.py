#!/usr/bin/env python3
"""Runs Manners and Waltz through our engine and through CLIPS 6.4.2 (clipspy 1.0.6) side by
side, on the same fact files, and prints rules fired, CPU seconds (median of N runs) and ratio.

    cargo build --release -p wismo-knowledge --example run_program
    python3 server/wismo-knowledge/benches/clips_compare.py [--runs 5]

Our engine runs as a subprocess (CPU time of the run only, measured inside it); CLIPS runs in
this process (time.process_time around env.run()). Fact loading is excluded for both.
"""
import argparse, os, statistics, subprocess, sys, time

import clips

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", "..", ".."))
FACTS = os.environ.get("WISMO_CLIPS_FACTS", "/work/shared/benchmarks/clips-facts")
TARGET = os.environ.get("CARGO_TARGET_DIR", os.path.join(ROOT, "target"))
OURS = os.path.join(TARGET, "release", "examples", "run_program")
WORKLOADS = [("manners", "manners128.fct"), ("waltz", "waltz50.fct")]


def run_clips(program, fct):
    env = clips.Environment()
    env.load(os.path.join(HERE, "programs", program + ".clp"))
    env.reset()
    env.load_facts(os.path.join(FACTS, fct))
    t = time.process_time()
    fired = env.run()
    return fired, time.process_time() - t


def run_ours(program, fct):
    out = subprocess.run([OURS, os.path.join(HERE, "programs", program + ".rules"), os.path.join(FACTS, fct)],
                         check=True, capture_output=True, text=True).stdout.split()
    return int(out[0]), float(out[1]), float(out[2])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=5)
    args = ap.parse_args()
    print(f"| workload | fired (ours) | fired (CLIPS 6.4.2) | CPU s ours (median of {args.runs}) | CPU s CLIPS (median) | ours / CLIPS |")
    print("|---|---|---|---|---|---|")
    for program, fct in WORKLOADS:
        ours, theirs = [], []
        for _ in range(args.runs):
            # Alternate the two so that load from other processes hits both alike.
            f_ours, cpu, wall = run_ours(program, fct)
            ours.append(cpu if cpu > 0 else wall)
            f_clips, t = run_clips(program, fct)
            theirs.append(t)
        mo, mc = statistics.median(ours), statistics.median(theirs)
        print(f"| {fct} | {f_ours} | {f_clips} | {mo:.3f} | {mc:.3f} | {mo / mc:.2f} |")
        if f_ours != f_clips:
            print(f"MISMATCH on {fct}: ours {f_ours}, CLIPS {f_clips}", file=sys.stderr)
            sys.exit(1)


if __name__ == "__main__":
    main()
