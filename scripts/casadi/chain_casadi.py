#!/usr/bin/env python3
"""The same law in CasADi: MIMO feedback linearization of the elastic-joint chain.

The model is read from a liectl .lie file and transcribed line by line into
CasADi SX: every `let` becomes a Python variable, in file order, and every
`der(x) = ...` a right-hand side.  The law is then the textbook one

    L_0 = y_i,  L_{k+1} = L_f L_k,  A_ij = L_{g_j} L_f^3 y_i,
    v_i = y_i*'''' + sum_k c_k (y_i*^(k) - L_k),   u = A^-1 (v - L_f^4 y),

with c = [p^4, 4p^3, 6p^2, 4p] from the controller's (s + p)^4.

    python3 chain_casadi.py N [N ...] --models DIR   # derive, generate chainN.c, measure

DIR holds chainN.lie as `cargo run -p liectl-tests --bin chain -- N` writes it
(scripts/casadi/run.sh makes them). Only the `fl` block's poles are read.
"""
import argparse
import json
import re
import sys
import time

import casadi as ca

# ---------------------------------------------------------------------------
# Reading the .lie file: a tiny, literal translator.
# ---------------------------------------------------------------------------

NAME_IN_BOX = re.compile(r"(\w+)\s+in\s+\[[^\]]*\]")


def read_model(path):
    """The lines of a .lie file, sorted by kind, in file order."""
    m = dict(params=[], consts=[], states=[], inputs=[], lets=[], ders={},
             outputs=[], poles={})
    for line in open(path):
        line = line.split("//")[0].strip()
        if not line:
            continue
        word, _, rest = line.partition(" ")
        if word in ("param", "const"):
            name, value = (s.strip() for s in rest.split("="))
            m[word + "s"].append((name, float(value)))
        elif word in ("state", "input"):
            m[word + "s"] += NAME_IN_BOX.findall(rest)
        elif word == "let":
            name, expr = (s.strip() for s in rest.split("=", 1))
            m["lets"].append((name, expr))
        elif word.startswith("der("):
            lhs, expr = (s.strip() for s in line.split("=", 1))
            m["ders"][lhs[4:-1]] = expr
        elif word == "output":
            name, expr = (s.strip() for s in rest.split("=", 1))
            m["outputs"].append((name, expr))
        elif word == "controller":
            if not rest.startswith("fl :"):
                continue
            for y, p in re.findall(r"poly(?:\.(\w+))?\s*=\s*\(s\s*\+\s*([\d.]+)\)\^4", rest):
                m["poles"][y or "y1"] = float(p)
    return m


def translate(expr, env):
    """A .lie expression as a CasADi expression: `^` is `**`, names are variables."""
    return eval(expr.replace("^", "**"),
                {"__builtins__": {}, "sin": ca.sin, "cos": ca.cos, "pi": ca.pi}, env)


# ---------------------------------------------------------------------------
# The law.
# ---------------------------------------------------------------------------

def feedback_linearization(m):
    """u = F(x, r, p): the `fl` controller of the .lie file, as a CasADi Function."""
    sym = {name: ca.SX.sym(name) for name in m["states"] + m["inputs"]}
    sym.update({name: ca.SX.sym(name) for name, _ in m["params"]})
    x = ca.vertcat(*[sym[s] for s in m["states"]])
    u = ca.vertcat(*[sym[s] for s in m["inputs"]])
    p = ca.vertcat(*[sym[s] for s, _ in m["params"]])

    # The model, exactly as written: consts are numbers, lets are variables.
    env = dict(sym)
    env.update(m["consts"])
    for name, expr in m["lets"]:
        env[name] = translate(expr, env)
    xdot = ca.vertcat(*[translate(m["ders"][s], env) for s in m["states"]])

    # x' = f(x) + g(x) u.
    f = ca.substitute(xdot, u, ca.SX.zeros(u.shape))
    g = ca.jacobian(xdot, u)

    n = len(m["outputs"])
    r = ca.SX.sym("r", 5 * n)          # y_i*, y_i*', ..., y_i*'''' per output
    L3, num = [], []
    for i, (y, expr) in enumerate(m["outputs"]):
        L = [translate(expr, env)]
        for k in range(4):
            L.append(ca.jtimes(L[k], x, f))           # L_f^(k+1) y_i, forward mode
        pole = m["poles"][y]
        gains = [pole**4, 4 * pole**3, 6 * pole**2, 4 * pole]
        v = r[5*i + 4] + sum(c * (r[5*i + k] - L[k]) for k, c in enumerate(gains))
        L3.append(L[3])
        num.append(v - L[4])

    A = ca.vertcat(*[ca.horzcat(*[ca.jtimes(L3[i], x, g[:, j]) for j in range(n)])
                     for i in range(n)])
    num = ca.vertcat(*num)
    law = num / A if n == 1 else ca.solve(A, num)
    return ca.Function("u", [x, r, p], [ca.cse(law)], ["x", "r", "p"], ["u"])


# ---------------------------------------------------------------------------
# Measurements.
# ---------------------------------------------------------------------------

CALLS = {ca.OP_SIN: "sin", ca.OP_COS: "cos", ca.OP_SQRT: "sqrt", ca.OP_POW: "pow",
         ca.OP_CONSTPOW: "pow", ca.OP_EXP: "exp", ca.OP_LOG: "log", ca.OP_TAN: "tan"}


def count(F):
    """Operations of F after CSE: everything but constants, inputs and outputs."""
    skip = {ca.OP_CONST, ca.OP_INPUT, ca.OP_OUTPUT}
    ops = [F.instruction_id(k) for k in range(F.n_instructions())]
    ops = [op for op in ops if op not in skip]
    calls = {}
    for op in ops:
        if op in CALLS:
            calls[CALLS[op]] = calls.get(CALLS[op], 0) + 1
    return dict(ops=len(ops), div=ops.count(ca.OP_DIV), calls=sum(calls.values()),
                call_kinds=calls)


def the_state(m):
    """q_i = 0.3 - 0.1 i, w_i = 0.2, th_i = q_i + 0.01, v_i = -0.1 (i from 0)."""
    value = {}
    for i in range(len(m["inputs"])):
        q = 0.3 - 0.1 * i
        value.update({f"q{i+1}": q, f"w{i+1}": 0.2, f"th{i+1}": q + 0.01, f"v{i+1}": -0.1})
    return [value[s] for s in m["states"]]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("N", type=int, nargs="+")
    ap.add_argument("--runs", type=int, default=3, help="best of this many (default 3)")
    ap.add_argument("--models", required=True, help="the directory of the chainN.lie files")
    ap.add_argument("--json", help="append one JSON line per N to this file")
    a = ap.parse_args()
    for N in a.N:
        path = f"{a.models}/chain{N}.lie"
        times, cpu = [], []
        for _ in range(a.runs):
            t0, c0 = time.perf_counter(), time.process_time()
            F = feedback_linearization(read_model(path))
            F.generate(f"chain{N}.c")
            times.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
        m = read_model(path)
        u = F(the_state(m), [0.0] * (5 * N), [v for _, v in m["params"]]).full().ravel()
        row = dict(N=N, derive_codegen_ms=1e3 * min(times),
                   all_ms=[1e3 * t for t in times], cpu_ms=1e3 * min(cpu), **count(F), u=[float(v) for v in u])
        print(f"N={N}: derive+codegen {row['derive_codegen_ms']:.1f} ms (best of {a.runs}; cpu {row['cpu_ms']:.1f} ms), "
              f"ops {row['ops']}, div {row['div']}, calls {row['calls']} {row['call_kinds']}")
        print(f"  u at the state = [{', '.join(repr(v) for v in row['u'])}]")
        sys.stdout.flush()
        if a.json:
            with open(a.json, "a") as out:
                out.write(json.dumps(row) + "\n")


if __name__ == "__main__":
    main()
