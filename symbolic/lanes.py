"""CasADi's scalar C of one function rewritten to run on several samples at once.

CasADi generates an SX function as straight-line C over scalars a00, a01, ...: loads from the
inputs, constants, + - * /, comparisons and a few libm calls, stores to the outputs. The same
statements over GCC/Clang vector types (``vector_size``) evaluate LANES samples at once, each lane
by the same IEEE operation on the same operands as the scalar code, so the values are the same
bit for bit (as long as nothing is contracted to a fused multiply-add: the library is built with
-ffp-contract=off), except which NaN's sign and payload a result carries where two NaNs meet,
which a compiler may order either way. Calls (sqrt, CasADi's casadi_fmax, ...) stay
calls of the same function per lane. Any statement of another form, or a load or store outside
the sizes CasADi's header gives, is refused at generation time, never guessed at.

Per-sample inputs and outputs are read and written at lane l from ``arg[i] + l * stride_i``
(the samples of a batch stored one after another); the shared ones (the model parameters, the
branch signs) are read once. The optimiser's evaluation of the criterion and its d2 derivatives
spent most of its time in the 82 divisions of headscan_ocp_at (x86-64's SSE2 divides two
doubles at once, AVX2 four); ``reciprocals`` leaves 11, one per value divided by, and the
functions' values then differ from CasADi's own by rounding, not by the lanes.
"""

from __future__ import annotations

import re

#: Functions of one or two doubles a generated statement may call: libm's and CasADi's helpers
#: (casadi_fmax, casadi_fabs, ... defined in the same source), each called per lane as is.
CALLS = {"sqrt", "fabs", "floor", "ceil", "sin", "cos", "tan", "asin", "acos", "atan", "atan2",
         "exp", "log", "pow", "sinh", "cosh", "tanh", "fmod", "casadi_fmax", "casadi_fmin",
         "casadi_fabs", "casadi_sign", "casadi_floor"}
_VAR = r"a\d+"
_NUM = r"-?(?:\d+\.?\d*(?:e[-+]?\d+)?|\.\d+(?:e[-+]?\d+)?)"
_DECL = re.compile(r"casadi_real ((?:a\d+, )*a\d+);")
_LOAD = re.compile(rf"({_VAR})=arg\[(\d+)\]\? arg\[\2\]\[(\d+)\] : 0;")
_CONST = re.compile(rf"({_VAR})=({_NUM});")
_COPY = re.compile(rf"({_VAR})=({_VAR});")
_BINARY = re.compile(rf"({_VAR})=\(({_VAR}|{_NUM})([-+*/])({_VAR}|{_NUM})\);")
_NEG = re.compile(rf"({_VAR})=\(-({_VAR})\);")
_COMPARE = re.compile(rf"({_VAR})=\(({_VAR})(<=|<|==|!=|&&|\|\|)({_VAR})\);")
_NOT = re.compile(rf"({_VAR})=\(!({_VAR})\);")
_SQ = re.compile(rf"({_VAR})=casadi_sq\(({_VAR})\);")
_CALL = re.compile(rf"({_VAR})=(\w+)\(({_VAR})(?:,({_VAR}))?\);")
_SELECT = re.compile(rf"({_VAR})=\(({_VAR})\?({_VAR}|{_NUM}):({_VAR}|{_NUM})\);")
_STORE = re.compile(rf"if \(res\[(\d+)\]!=0\) res\[\1\]\[(\d+)\]=({_VAR});")


class LaneError(ValueError):
    """A statement of the generated function has a form the rewrite does not know."""


def _sizes(spec: str) -> tuple[int, ...]:
    """Entries of each argument in CasADi's header list 'd2,X[4],A[2x3],S[4x4,10nz]'."""
    sizes = []
    for arg in re.findall(r"\w+(?:\[[^\]]*\])?", spec):
        shape = re.fullmatch(r"\w+(?:\[(\d+)(?:x(\d+))?(?:,(\d+)nz)?\])?", arg)
        if shape is None:
            raise LaneError(f"no size in the argument {arg!r}")
        rows, cols, nz = shape.groups()
        sizes.append(int(nz) if nz else int(rows or 1) * int(cols or 1))
    return tuple(sizes)


def function_body(source: str, name: str) -> tuple[list[str], tuple[int, ...], tuple[int, ...]]:
    """The statements of CasADi's function ``name`` in its generated C (one per line) and the
    entries of each input and output, from the header CasADi writes above it."""
    head = re.search(rf"/\* {re.escape(name)}:\((.*?)\)->\((.*?)\) \*/\n"
                     rf"static int (casadi_f\d+)\(", source)
    if head is None:
        raise LaneError(f"{name} is not in the generated source")
    start = source.index("{", head.end()) + 1
    end = source.index("\n}\n", start)
    body = [s.strip() for s in source[start:end].splitlines() if s.strip()]
    return body, _sizes(head.group(1)), _sizes(head.group(2))


def _check_strides(name: str, strides: tuple[int, ...], sizes: tuple[int, ...]) -> None:
    """LaneError unless every input is shared (0) or one sample's entries apart."""
    if len(strides) != len(sizes) or any(st not in (0, n) for st, n in zip(strides, sizes,
                                                                           strict=True)):
        raise LaneError(f"{name}: strides {strides} do not fit the inputs' sizes {sizes} "
                        f"(0 for a shared input, else its size)")


def lane_function(name: str, parsed: tuple[list[str], tuple[int, ...], tuple[int, ...]],
                  c_name: str, strides: tuple[int, ...], lanes: int, attributes: str = "") -> str:
    """C of ``c_name``(arg, res): CasADi's ``name`` (parsed: its function_body) on ``lanes``
    samples at once. strides: the doubles between two samples of each input (0: shared by
    every lane); every output is per sample, as many doubles apart as it has entries."""
    body, in_sizes, out_sizes = parsed
    lanes_list = range(lanes)

    def per_lane(expr: str) -> str:
        return "{" + ", ".join(expr.format(l=lane) for lane in lanes_list) + "};"

    out = [f"static {attributes}void {c_name}(const double **arg, double **res) {{"]
    for s in body:
        if m := _DECL.fullmatch(s):
            out.append(f"  hs_lanes{lanes} {m.group(1)};")
        elif m := _LOAD.fullmatch(s):
            v, i, j = m.group(1), int(m.group(2)), int(m.group(3))
            if i >= len(in_sizes) or j >= in_sizes[i]:
                raise LaneError(f"{name}: a load outside the inputs: {s}")
            stride = strides[i]
            out.append(f"  {v}=(hs_lanes{lanes})" + per_lane(f"arg[{i}][{{l}}*{stride}+{j}]"))
        elif m := _CONST.fullmatch(s):
            out.append(f"  {m.group(1)}=(hs_lanes{lanes})" + per_lane(m.group(2)))
        elif (m := _COPY.fullmatch(s)) or (m := _NEG.fullmatch(s)) or (
                m := _BINARY.fullmatch(s)):
            out.append(f"  {s}")  # the vector types' own + - * / and negation, lane by lane
        elif m := _COMPARE.fullmatch(s):
            v, a, op, b = m.groups()
            out.append(f"  {v}=(hs_lanes{lanes})" + per_lane(f"({a}[{{l}}]{op}{b}[{{l}}])"))
        elif m := _NOT.fullmatch(s):
            out.append(f"  {m.group(1)}=(hs_lanes{lanes})" + per_lane(f"(!{m.group(2)}[{{l}}])"))
        elif m := _SELECT.fullmatch(s):
            v, cond, a, b = m.groups()
            pick = [f"{x}[{{l}}]" if re.fullmatch(_VAR, x) else x for x in (a, b)]
            out.append(f"  {v}=(hs_lanes{lanes})"
                       + per_lane(f"({cond}[{{l}}]?{pick[0]}:{pick[1]})"))
        elif m := _SQ.fullmatch(s):
            out.append(f"  {m.group(1)}=({m.group(2)}*{m.group(2)});")  # casadi_sq: x*x
        elif (m := _CALL.fullmatch(s)) and m.group(2) in CALLS:
            v, fn, a, b = m.groups()
            args = f"{a}[{{l}}]" + (f", {b}[{{l}}]" if b else "")
            out.append(f"  {v}=(hs_lanes{lanes})" + per_lane(f"{fn}({args})"))
        elif m := _STORE.fullmatch(s):
            i, j, v = int(m.group(1)), int(m.group(2)), m.group(3)
            if i >= len(out_sizes) or j >= out_sizes[i]:
                raise LaneError(f"{name}: a store outside the outputs: {s}")
            out.append("  " + " ".join(f"res[{i}][{lane * out_sizes[i] + j}]={v}[{lane}];"
                                       for lane in lanes_list))
        elif s == "return 0;":
            continue
        else:
            raise LaneError(f"{name}: no lane form for the statement {s!r}")
    out.append("}")
    return "\n".join(out) + "\n"


_FUNCTION = re.compile(r"(static int casadi_f\d+\([^)]*\) \{\n)(.*?)(\n\}\n)", re.S)
_DIVIDE = re.compile(rf"({_VAR})=\(({_VAR}|1\.)/({_VAR})\);")
_ASSIGN = re.compile(rf"({_VAR})=")


def reciprocals(source: str) -> str:
    """CasADi's generated C with every division x / b by a register rewritten as x * (1 / b),
    one 1 / b for each value of b: the optimiser's stage function (headscan_ocp_at) divides 82
    times a sample by 11 values, which the chain rule repeats (d(u / b) = (du - (u / b) db) /
    b). A value is known by its statement, its operands by their values (value numbering), so
    that 1 / b is reused only where b is the same operation on the same operands, the same
    bits. A product differs from the quotient by at most an ulp; a quotient costs several
    products' time, and these divisions were most of the evaluation's. Every function of the
    source is rewritten alike, so that a function split in two (CasADi's extract_parametric:
    _fixed, _at) still gives its whole's values bit for bit."""
    def function(m: re.Match) -> str:
        body = m.group(2).split("\n")
        regs = [int(r[1:]) for line in body if (d := _DECL.fullmatch(line.strip()))
                for r in d.group(1).split(", ")]
        if not regs:
            return m.group(0)
        width, fresh = max(len(str(max(regs))), 2), max(regs) + 1
        value: dict[str, int] = {}      # register -> its value's number
        numbers: dict[str, int] = {}    # statement with its operands' numbers -> number
        made: dict[int, str] = {}       # value number of b -> the register holding 1 / b
        added: list[str] = []
        out = []

        def number(rhs: str) -> int:
            key = re.sub(_VAR, lambda r: f"#{value.get(r.group(0), r.group(0))}", rhs)
            return numbers.setdefault(key, len(numbers))

        for line in body:
            st = line.strip()
            if d := _DIVIDE.fullmatch(st):
                v, num, den = d.groups()
                if den not in value:
                    raise LaneError(f"{m.group(1).split('(')[0]}: a division by {den} before "
                                    f"any statement assigned it: {st!r}")
                b = value[den]
                if b not in made:
                    made[b] = f"a{fresh:0{width}d}"
                    fresh += 1
                    added.append(made[b])
                    out.append(f"  {made[b]}=(1./{den});")
                    value[made[b]] = number(f"(1./{den})")
                rhs = made[b] if num == "1." else f"({num}*{made[b]})"
                out.append(f"  {v}={rhs};")
                value[v] = number(rhs)
                continue
            if a := _ASSIGN.match(st):
                value[a.group(1)] = number(st[a.end():])
            out.append(line)
        if added:
            last = max(i for i, line in enumerate(out) if _DECL.fullmatch(line.strip()))
            out.insert(last + 1, f"  casadi_real {', '.join(added)};")
        return m.group(1) + "\n".join(out) + m.group(3)

    return _FUNCTION.sub(function, source)


def lane_types(lanes: tuple[int, ...]) -> str:
    """The vector types hs_lanes<n> of n doubles."""
    return "".join(f"typedef double hs_lanes{n} __attribute__((vector_size({8 * n})));\n"
                   for n in lanes)


def samples_function(source: str, name: str, c_name: str, strides: tuple[int, ...]) -> str:
    """C of ``c_name``(n, arg, res): CasADi's ``name`` at n samples, input i of sample k at
    arg[i] + k * strides[i] (0: shared), output i at res[i] + k * its size, four lanes at a
    time where the processor has AVX2 (x86), then two (SSE2 on x86-64; any GCC/Clang target's
    vectors elsewhere); a last odd sample runs in both lanes of a copy, so that every value
    comes from the same statements."""
    parsed = function_body(source, name)
    _, in_sizes, sizes = parsed
    _check_strides(name, strides, in_sizes)
    n_in, n_out = len(strides), len(sizes)
    per = [i for i, st in enumerate(strides) if st]
    lanes2, lanes4 = f"{c_name}_lanes2", f"{c_name}_lanes4"

    def at(k: str, indent: str) -> list[str]:
        return [f"{indent}a[{i}] = arg[{i}] + {k} * {strides[i]};" if strides[i]
                else f"{indent}a[{i}] = arg[{i}];" for i in range(n_in)] + [
                f"{indent}r[{i}] = res[{i}] + {k} * {sizes[i]};" for i in range(n_out)]

    pad_in = sum(2 * strides[i] for i in per)
    lines = [
        "#if defined(__i386__) && !defined(__SSE2_MATH__)",
        "#error the scalar code's x87 excess precision would differ from the lanes': build "
        "with -msse2 -mfpmath=sse",
        "#endif",
        lane_types((2, 4)).rstrip("\n"),
        lane_function(name, parsed, lanes2, strides, 2).rstrip("\n"),
        "#if defined(__x86_64__)",
        lane_function(name, parsed, lanes4, strides, 4,
                      '__attribute__((target("avx2"))) ').rstrip("\n"),
        "#endif",
        f"/* {name} at n samples (symbolic/lanes.py): the values of {name} bit for bit. Every "
        f"arg[i] and res[i] non-NULL (no input read as 0 or output skipped, as {name} "
        f"allows). */",
        f"void {c_name}(int n, const double **arg, double **res) {{",
        f"  const double *a[{n_in}];",
        f"  double *r[{n_out}];",
        f"  double in[{pad_in}], out[{2 * sum(sizes)}];",
        "  long k = 0;",
        "  int j;",
        "#if defined(__x86_64__)",
        '  if (__builtin_cpu_supports("avx2"))',
        "    for (; k + 4 <= n; k += 4) {",
        *at("k", "      "),
        f"      {lanes4}(a, r);",
        "    }",
        "#endif",
        "  for (; k + 2 <= n; k += 2) {",
        *at("k", "    "),
        f"    {lanes2}(a, r);",
        "  }",
        "  if (k < n) {",
        "    /* the last sample in both lanes */",
    ]
    offset = 0
    for i in range(n_in):
        if strides[i]:
            lines += [f"    for (j = 0; j < {strides[i]}; ++j)",
                      f"      in[{offset} + j] = in[{offset + strides[i]} + j] = "
                      f"arg[{i}][k * {strides[i]} + j];",
                      f"    a[{i}] = in + {offset};"]
            offset += 2 * strides[i]
        else:
            lines.append(f"    a[{i}] = arg[{i}];")
    offset = 0
    for i in range(n_out):
        lines.append(f"    r[{i}] = out + {offset};")
        offset += 2 * sizes[i]
    lines.append(f"    {lanes2}(a, r);")
    offset = 0
    for i in range(n_out):
        lines += [f"    for (j = 0; j < {sizes[i]}; ++j) res[{i}][k * {sizes[i]} + j] = "
                  f"out[{offset} + j];"]
        offset += 2 * sizes[i]
    lines += ["  }", "}"]
    return "\n".join(lines) + "\n"
