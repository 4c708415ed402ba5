#!/usr/bin/env python3
"""Import circles between the modules of the library and of the CLI (issue 20).

A node is a top-level module: `crates/lrfcal/src/X.rs` or `crates/lrfcal/src/X/...` is `X`
(the crate root's re-exports are resolved: `crate::checks` is `calib`, `crate::Options` is
`calib`), and each file of `crates/lrfcal-cli/src` is one command module. An edge A -> B is a
path `crate::B` anywhere in A's code (comments and doc comments are not code), including the
tests inside A (`#[cfg(test)]`). A circle is a strongly connected component of more than one
node; each is printed with one of its cycles. Exit status 1 when there is one.

Usage: python3 .ci/import-cycles.py [--edges]
"""
import os
import re
import sys

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
PATH = re.compile(r"\bcrate::([A-Za-z_][A-Za-z0-9_]*)")
GROUP = re.compile(r"\bcrate::\{([^}]*)\}")


def code_lines(path):
    with open(path, encoding="utf-8") as f:
        for line in f:
            s = line.strip()
            if s.startswith("//"):
                continue
            yield line.split("//")[0] if "\"" not in line else line


def reexports(lib_rs):
    """Names the crate root re-exports: `pub use calib::{calibrate, Calibration}` maps each
    name to `calib`."""
    out = {}
    text = open(lib_rs, encoding="utf-8").read()
    for m in re.finditer(r"pub use ([a-z_0-9]+)::(\{[^}]*\}|[A-Za-z_0-9]+)\s*;", text):
        names = m.group(2).strip("{}")
        for n in names.split(","):
            n = n.strip().split(" as ")[-1].strip()
            if n:
                out[n] = m.group(1)
    return out


def graph(src, node_of, resolve):
    g = {}
    for dirpath, _, files in os.walk(src):
        for fn in files:
            if not fn.endswith(".rs"):
                continue
            p = os.path.join(dirpath, fn)
            a = node_of(os.path.relpath(p, src))
            if a is None:
                continue
            g.setdefault(a, set())
            for line in code_lines(p):
                segs = [m.group(1) for m in PATH.finditer(line)]
                for m in GROUP.finditer(line):
                    segs += [x.strip().split("::")[0] for x in m.group(1).split(",")]
                for seg in segs:
                    b = resolve(seg)
                    if b and b != a:
                        g[a].add(b)
    return g


def sccs(g):
    """Tarjan's strongly connected components."""
    index, low, on, stack, out = {}, {}, set(), [], []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(g.get(v, ())):
            if w not in g:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            out.append(sorted(comp))

    sys.setrecursionlimit(10000)
    for v in sorted(g):
        if v not in index:
            visit(v)
    return out


def a_cycle(g, comp):
    """One cycle through the component's first node (breadth-first back to it)."""
    start, inside = comp[0], set(comp)
    prev, frontier = {start: None}, [start]
    while frontier:
        nxt = []
        for v in frontier:
            for w in sorted(g[v] & inside):
                if w == start:
                    path = [v]
                    while prev[path[-1]] is not None:
                        path.append(prev[path[-1]])
                    return list(reversed(path)) + [start]
                if w not in prev:
                    prev[w] = v
                    nxt.append(w)
        frontier = nxt
    return comp


def main():
    lib = os.path.join(ROOT, "crates", "lrfcal", "src")
    re_exp = reexports(os.path.join(lib, "lib.rs"))
    top = {os.path.splitext(f)[0] for f in os.listdir(lib)} - {"lib"}

    def lib_node(rel):
        first = rel.split(os.sep)[0]
        return None if first == "lib.rs" else os.path.splitext(first)[0]

    def lib_resolve(seg):
        if seg in top:
            return seg
        return re_exp.get(seg)

    cli = os.path.join(ROOT, "crates", "lrfcal-cli", "src")
    cli_top = {os.path.splitext(f)[0] for f in os.listdir(cli)} - {"main"}

    def cli_node(rel):
        return None if rel == "main.rs" else os.path.splitext(rel.split(os.sep)[0])[0]

    bad = 0
    for name, g in [
        ("lrfcal", graph(lib, lib_node, lib_resolve)),
        ("lrfcal-cli", graph(cli, cli_node, lambda s: s if s in cli_top else None)),
    ]:
        if "--edges" in sys.argv:
            for a in sorted(g):
                print(f"{name}: {a} -> {', '.join(sorted(g[a]))}")
        circles = [c for c in sccs(g) if len(c) > 1]
        n_edges = sum(len(v) for v in g.values())
        if not circles:
            print(f"{name}: {len(g)} modules, {n_edges} edges, no import circle")
        for c in circles:
            bad = 1
            print(f"{name}: import circle among {', '.join(c)}: {' -> '.join(a_cycle(g, c))}")
    sys.exit(bad)


if __name__ == "__main__":
    main()
