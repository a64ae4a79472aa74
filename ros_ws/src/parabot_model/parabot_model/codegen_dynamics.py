"""
Generate ``_dynamics_generated.py``: closed-form motor torques from a symbolic Newton–Euler.

The same recursion as ``dynamics.py`` (thesis 3.5–3.21 on the tree cut at joint 7, then
``G^T``, rotor inertia and friction) is run in sympy on symbols; common subexpressions are
eliminated (``sympy.cse``); subexpressions of the parameters alone are hoisted into a factory
evaluated once when the robot is loaded. Two flavours are written from the same expressions:
a scalar function on floats using ``math`` (single states) and a numpy function on arrays
(batches).

Parameters whose value is exactly zero in the config the file is generated from (e.g. the
off-diagonal inertias of symmetric bodies, gx, gy) are generated as structural zeros; the list
of them is written into the file and :func:`pattern_matches` tells whether a description can
use the generated code (otherwise dynamics.py keeps the numeric reference).

Run ``python -m parabot_model.codegen_dynamics [config.yaml] [--check]``; a test checks that
the committed file is what this generator writes from config/parabot.yaml.
"""

import math
from pathlib import Path
import sys

import sympy as sp
from sympy.printing.pycode import PythonCodePrinter

from .description import default_config_path, load_description
from .dynamics import MOTOR_NAMES, parameter_values, structure_key
from .geometry import Geometry
from .inertia import parse_design

TREE = (1, 2, 3, 4, 5, 6)
OUT_PATH = Path(__file__).with_name('_dynamics_generated.py')


def _exact(v):
    """cos/sin of a multiple of pi/2 as an exact number."""
    for k in (-1, 0, 1):
        if abs(v - k) < 1e-14:
            return sp.Integer(k)
    return sp.Float(v, 17)


def build_expressions(desc, model, with_wrench):
    """Symbolic motor torques (4 expressions) with structural zeros substituted."""
    import numpy as np
    values = parameter_values(desc, model)
    psym = {name: (sp.Integer(0) if v == 0.0 else sp.Symbol(name)) for name, v in values.items()}
    q = [sp.Symbol(f'q{n}') for n in MOTOR_NAMES]
    qd = [sp.Symbol(f'qd{n}') for n in MOTOR_NAMES]
    qdd = [sp.Symbol(f'qdd{n}') for n in MOTOR_NAMES]
    wr = [sp.Symbol(n) for n in ('fx', 'fy', 'fz', 'mx', 'my', 'mz')] if with_wrench \
        else [sp.Integer(0)] * 6

    geo = Geometry(desc)
    zero = geo.joint_angles(np.zeros(4))
    G = np.stack([geo.joint_angles(np.eye(4)[i]) - zero for i in range(4)], axis=1)
    Gi = [[int(round(x)) for x in row] for row in G]
    # cos / sin of each distinct linear combination of motor angles
    combos = {}
    trig = {}
    for j in TREE:
        key = tuple(Gi[j - 1])
        if key not in combos:
            name = '_'.join(f'{c:+d}{n}' for c, n in zip(key, MOTOR_NAMES) if c)
            name = name.replace('+', 'p').replace('-', 'm')
            combos[key] = (sp.Symbol(f'c_{name}'), sp.Symbol(f's_{name}'))
    for j in TREE:
        c, s = combos[tuple(Gi[j - 1])]
        off = float(zero[j - 1]) + desc.mdh[j - 1].theta_offset
        co, so = _exact(math.cos(off)), _exact(math.sin(off))
        trig[j] = (co * c - so * s, so * c + co * s)

    thd = [sum(Gi[j][i] * qd[i] for i in range(4)) for j in range(7)]
    thdd = [sum(Gi[j][i] * qdd[i] for i in range(4)) for j in range(7)]
    rows = {r.index: r for r in desc.mdh}
    A, P = {}, {}
    for j in TREE:
        row = rows[j]
        ct, st = trig[j]
        ca, sa = _exact(math.cos(row.alpha)), _exact(math.sin(row.alpha))
        d, r = psym[f'd_{j}'], psym[f'r_{j}']
        A[j] = sp.Matrix([[ct, -st, 0], [ca * st, ca * ct, -sa], [sa * st, sa * ct, ca]])
        P[j] = sp.Matrix([d, -r * sa, r * ca])
    zero3 = sp.zeros(3, 1)
    w = {0: zero3}
    wd = {0: zero3}
    vd = {0: -sp.Matrix([psym['gx'], psym['gy'], psym['gz']])}
    F, N = {}, {}
    ez = sp.Matrix([0, 0, 1])
    for j in TREE:
        i = rows[j].antecedent
        At = A[j].T
        wi = At * w[i]
        w[j] = wi + thd[j - 1] * ez
        wd[j] = At * wd[i] + thdd[j - 1] * ez + wi.cross(thd[j - 1] * ez)
        vd[j] = At * (vd[i] + wd[i].cross(P[j]) + w[i].cross(w[i].cross(P[j])))
        ms = sp.Matrix([psym[f'MX{j}'], psym[f'MY{j}'], psym[f'MZ{j}']])
        XX, XY, XZ = psym[f'XX{j}'], psym[f'XY{j}'], psym[f'XZ{j}']
        YY, YZ, ZZ = psym[f'YY{j}'], psym[f'YZ{j}'], psym[f'ZZ{j}']
        J = sp.Matrix([[XX, XY, XZ], [XY, YY, YZ], [XZ, YZ, ZZ]])
        F[j] = psym[f'M{j}'] * vd[j] + wd[j].cross(ms) + w[j].cross(w[j].cross(ms))
        N[j] = J * wd[j] + w[j].cross(J * w[j]) + ms.cross(vd[j])
    # tool wrench -> body 4 (frame 4, about O4): R04 = A1 A2 A3 A4
    ext = {}
    if with_wrench:
        R04 = A[1] * A[2] * A[3] * A[4]
        f0 = sp.Matrix(wr[:3])
        m0 = sp.Matrix(wr[3:])
        tool = sp.Matrix([psym['tool_x'], psym['tool_y'], psym['tool_z']])
        r_tool = R04 * tool
        ext[4] = (R04.T * f0, R04.T * (m0 + r_tool.cross(f0)))
    children = {j: [k for k in TREE if rows[k].antecedent == j] for j in TREE}
    f, m = {}, {}
    for j in reversed(TREE):
        fj, mj = F[j], N[j]
        for k in children[j]:
            fk = A[k] * f[k]
            fj = fj + fk
            mj = mj + A[k] * m[k] + P[k].cross(fk)
        if j in ext:
            fj = fj + ext[j][0]
            mj = mj + ext[j][1]
        f[j], m[j] = fj, mj
    tau_tree = [m[j][2] if j in m else sp.Integer(0) for j in range(1, 8)]
    out = []
    for i, n in enumerate(MOTOR_NAMES):
        t = sum(Gi[j][i] * tau_tree[j] for j in range(7))
        t = t + psym[f'Ia{n}'] * qdd[i]
        out.append(t)
    symbols = {'q': q, 'qd': qd, 'qdd': qdd, 'wrench': wr if with_wrench else [],
               'combos': combos}
    return out, symbols, psym, values


def closed_form(desc, model):
    """
    Compute the terms A, c, g and J^T of the closed-loop model from the symbolic NE torques.

    From the symbolic Newton–Euler torques, the terms of the closed-loop model
    tau = A(q) qdd + c(q, qd) + g(q) + J(q)^T w:

    * ``A_ij = d tau_i / d qdd_j`` and ``g_i = tau_i(q, 0, 0)`` read off the NE expressions,
      simplified (trigsimp) in terms of cos/sin of the motor angles;
    * the tool-wrench coefficients ``d tau_i / d w_k`` read off the NE expressions with a wrench;
    * the velocity terms by the Christoffel symbols of A (the projected tree is a Lagrangian
      system in the motor coordinates). dynamics.py checks the result against the numeric NE.
    """
    plain, syms, psym, values = build_expressions(desc, model, False)
    wrenched, wsyms, _, _ = build_expressions(desc, model, True)
    q, qd, qdd = syms['q'], syms['qd'], syms['qdd']
    fun = {}
    for key, (c, s) in list(syms['combos'].items()):
        arg = sum(k * x for k, x in zip(key, q))
        fun[c], fun[s] = sp.cos(arg), sp.sin(arg)
    still = dict.fromkeys(qd + qdd, 0)
    gvec = [psym['gx'], psym['gy'], psym['gz']]
    nograv = {g: 0 for g in gvec if g != 0}

    def is_sin_power(t):
        return t.is_Pow and isinstance(t.base, sp.sin) and t.exp.is_Integer and t.exp >= 2

    def lower_sin_power(t):
        x = t.base.args[0]
        return (1 - sp.cos(x) ** 2) * sp.sin(x) ** (t.exp - 2)

    def simp(e):
        """
        Expand in cos/sin of the motor angles and reduce modulo sin^2 + cos^2 = 1.

        This makes identities like the wrist's cos^2 q4 + sin^2 q4 cancel exactly.
        """
        e = sp.expand(e.xreplace(fun), trig=True)
        while e.has(sp.sin) and any(is_sin_power(t) for t in sp.preorder_traversal(e)):
            e = sp.expand(e.replace(is_sin_power, lower_sin_power))
        return e

    A = sp.zeros(4, 4)
    for i in range(4):
        for j in range(i, 4):
            A[i, j] = simp(sp.diff(plain[i], qdd[j]).subs(still).subs(nograv))
            A[j, i] = A[i, j]
    grav = [simp(e.subs(still)) for e in plain]
    wr = wsyms['wrench']
    Jt = [[simp(sp.diff(wrenched[i], w).subs(still).subs(nograv)) for w in wr]
          for i in range(4)]
    cor = []
    for i in range(4):
        h = 0
        for j in range(4):
            for k in range(j, 4):
                c = (sp.diff(A[i, j], q[k]) + sp.diff(A[i, k], q[j]) - sp.diff(A[j, k], q[i])) / 2
                h += (c if j == k else 2 * c) * qd[j] * qd[k]
        cor.append(sp.factor_terms(sp.expand(h)))
    return {'A': A, 'g': grav, 'Jt': Jt, 'cor': cor, 'q': q, 'qd': qd, 'qdd': qdd, 'w': wr,
            'values': values, 'psym': psym}


class _Printer(PythonCodePrinter):
    """Python code with x*x for squares."""

    def _print_Pow(self, expr, rational=False):
        if expr.exp == 2 and expr.base.is_Symbol:
            b = self._print(expr.base)
            return f'{b}*{b}'
        return super()._print_Pow(expr, rational)


def regroup(e, state_symbols, coefficients):
    """
    Rewrite e as a polynomial in the state atoms with one symbol per distinct coefficient.

    Write e as a polynomial in the state atoms (trig functions of q, qd, qdd, wrench) whose
    coefficients are parameter expressions; each distinct coefficient becomes a symbol
    (``coefficients`` maps expression -> symbol), computed once in the factory: these are
    the regrouped parameters.
    """
    e = sp.expand(e)
    gens = sorted(e.atoms(sp.cos, sp.sin), key=sp.default_sort_key)
    gens += [x for x in state_symbols if e.has(x)]
    if not gens:
        return e
    out = 0
    for powers, coeff in sp.Poly(e, *gens).terms():
        mono = sp.Mul(*[g ** k for g, k in zip(gens, powers)])
        coeff = sp.factor_terms(coeff)
        if coeff.is_Number or coeff.is_Symbol or (
                coeff.is_Mul and len(coeff.args) == 2 and coeff.args[0].is_Number
                and coeff.args[1].is_Symbol):
            out += coeff * mono
            continue
        if coeff not in coefficients:
            coefficients[coeff] = sp.Symbol(f'k{len(coefficients)}')
        out += coefficients[coeff] * mono
    return out


def _prepare(args, exprs):
    """Regroup and CSE once: (hoisted parameter assignments, body assignments, outputs)."""
    states = [sp.Symbol(a) for a in args]
    coefficients = {}
    exprs = [regroup(e, states, coefficients) for e in exprs]
    ksyms = list(coefficients.values())
    krepl, kred = sp.cse(list(coefficients.keys()), symbols=sp.numbered_symbols('kk'),
                         optimizations='basic')
    hoisted = list(krepl) + list(zip(ksyms, kred))
    repl, reduced = sp.cse(exprs, symbols=sp.numbered_symbols('x'), optimizations='basic')
    return hoisted, list(repl), reduced


def _function_text(name, args, prepared, param_names, flavour, doc, friction=False):
    """
    Generate the text of a factory ``make_<name>(p)`` and the operation count of its body.

    One factory ``make_<name>(p)`` returning the function of `args`; the regrouped
    parameter coefficients are computed in the factory. `friction` (scalar flavour) adds the
    Coulomb and viscous friction of the motor joints to the outputs (qd* arguments).
    """
    hoisted, body, reduced = prepared
    printer = _Printer({'fully_qualified_modules': True})
    prefix = '' if flavour == 'scalar' else 'np.'

    def code(e):
        return printer.doprint(e).replace('math.', prefix)

    used = set()
    for _, e in hoisted:
        used |= {x.name for x in e.free_symbols}
    for e in [e for _, e in body] + reduced:
        used |= {x.name for x in e.free_symbols}
    L = [f'def make_{name}(p):', f'    """{doc}"""']
    for n in param_names:
        if n in used:
            L.append(f'    {n} = p[{n!r}]')
    for x, e in hoisted:
        L.append(f'    {x} = {code(e)}')
    if flavour == 'scalar':
        L.append(f'    def {name}({", ".join(args)}, cos=math.cos, sin=math.sin):')
    else:
        L.append(f'    def {name}({", ".join(args)}):')
    for x, e in body:
        L.append(f'        {x} = {code(e)}')
    if friction:
        for n in MOTOR_NAMES:
            L.insert(2, f'    Fv{n} = p[{"Fv" + n!r}]')
            L.insert(2, f'    Fs{n} = p[{"Fs" + n!r}]')
        outs = []
        for n, e in zip(MOTOR_NAMES, reduced):
            v = f'qd{n}'
            outs.append(f'{code(e)} + Fv{n}*{v} + (Fs{n} if {v} > 0.0 else -Fs{n} if {v} < 0.0 '
                        f'else 0.0)')
        L.append(f'        return [{", ".join(outs)}]')
    elif flavour == 'scalar':
        L.append(f'        return [{", ".join(code(e) for e in reduced)}]')
    else:
        L.append(f'        return ({", ".join(code(e) for e in reduced)},)')
    L.append(f'    return {name}')
    ops = sum(sp.count_ops(e) for _, e in body) + sum(sp.count_ops(e) for e in reduced)
    return '\n'.join(L), int(ops)


HEADER = '''# flake8: noqa
"""GENERATED by parabot_model.codegen_dynamics from {source} -- do not edit.

Closed-loop motor torques (motor order joint1, joint2, joint5, joint4)
tau = A(q) qdd + c(q, qd) + g(q) [+ J(q)^T w], rigid bodies and rotor inertia, derived from the
symbolic Newton-Euler recursion on the tree cut at joint 7 projected by G^T (thesis 3.5-3.21,
3.99b). Friction is added by the caller. Regenerate with
``python -m parabot_model.codegen_dynamics``; dynamics.py checks it against the numeric NE.
"""

import math

import numpy as np

# parameters generated as structural zeros (must be exactly 0 in a config using this file)
ZERO_PARAMETERS = {zeros!r}
STRUCTURE = {structure!r}
PARAMETERS = {names!r}
OPERATION_COUNT = {ops!r}
'''

# closed-form pieces, printed for the record (and the errata cross-check)
CLOSED_FORM_DOC = '''
# A(q), upper triangle (row, column, expression):
{A}
# g(q):
{g}
'''


def generate(desc, model, source='config/parabot.yaml'):
    cf = closed_form(desc, model)
    values = cf['values']
    # friction is added as code, not as symbols: never a structural zero
    friction_names = {f'{k}{n}' for k in ('Fs', 'Fv') for n in MOTOR_NAMES}
    zeros = sorted(n for n, v in values.items() if v == 0.0 and n not in friction_names)
    names = sorted(n for n, v in values.items() if v != 0.0 or n in friction_names)
    q, qd, qdd, w = cf['q'], cf['qd'], cf['qdd'], cf['w']
    A, g, Jt, cor = cf['A'], cf['g'], cf['Jt'], cf['cor']
    tau = [sum(A[i, j] * qdd[j] for j in range(4)) + cor[i] + g[i] for i in range(4)]
    tau_w = [tau[i] + sum(Jt[i][k] * w[k] for k in range(6)) for i in range(4)]
    mass = [A[i, j] for i in range(4) for j in range(4)]
    bias = [cor[i] + g[i] for i in range(4)]
    qn = [x.name for x in q]
    qdn = [x.name for x in qd]
    qddn = [x.name for x in qdd]
    wn = [x.name for x in w]
    pieces, ops = [], {}
    specs = [
        ('tau', qn + qdn + qddn, tau, 'motor torques'),
        ('tau_wrench', qn + qdn + qddn + wn, tau_w, 'motor torques with a tool wrench'),
        ('mass', qn, mass, 'A(q) row-major, 16 entries'),
        ('bias', qn + qdn, bias, 'c(q, qd) + g(q)'),
    ]
    prepared = [_prepare(args, exprs) for _, args, exprs, _ in specs]
    for flavour in ('scalar', 'batch'):
        for (name, args, _, what), prep in zip(specs, prepared):
            doc = (f'Bind parameters (dict); {what}: floats in, list of floats out.'
                   if flavour == 'scalar' else
                   f'Bind parameters (dict); {what}: arrays (N,) in, tuple of arrays out.')
            text, n = _function_text(f'{name}_{flavour}', args, prep, names, flavour, doc)
            pieces.append(text)
            ops[f'{name}_{flavour}'] = n
            if name in ('tau', 'tau_wrench') and flavour == 'scalar':
                text, _ = _function_text(f'{name}_friction_scalar', args, prep, names, flavour,
                                         doc.replace(what, what + ' + friction'), True)
                pieces.append(text)
    record = CLOSED_FORM_DOC.format(
        A='\n'.join(f'#   A[{i}][{j}] = {A[i, j]}' for i in range(4) for j in range(i, 4)),
        g='\n'.join(f'#   g[{i}] = {g[i]}' for i in range(4)))
    text = HEADER.format(source=source, zeros=zeros, structure=structure_key(desc),
                         names=names, ops=ops)
    return text + record + '\n\n' + '\n\n\n'.join(pieces) + '\n'


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    check = '--check' in argv
    args = [a for a in argv if a != '--check']
    if args:
        path = Path(args[0])
    else:
        path = default_config_path()
    desc = load_description(path)
    text = generate(desc, parse_design(desc))
    if check:
        same = OUT_PATH.is_file() and OUT_PATH.read_text() == text
        print(f'{OUT_PATH}: {"up to date" if same else "STALE"}')
        return 0 if same else 1
    OUT_PATH.write_text(text)
    print(f'wrote {OUT_PATH} ({len(text.splitlines())} lines)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
