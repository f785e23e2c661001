"""Emit OSQP embedded solvers (``codegen(..., parameters='matrices')``) as per-instance workspaces.

OSQP's code generator serialises a set-up solver into file-scope globals
(``OSQPSolver <prefix>solver`` and the arrays it points to). A controller
in firmware must not keep mutable state in globals (two ``feasctrl_t``
instances of one robot must not interfere), so this module rewrites the
emitted ``<prefix>workspace.c`` into

* a struct type holding every one of those globals as a member, and
* a ``bind`` function that fills a caller-owned instance: it copies the
  set-up values from ``static const`` tables and wires the internal pointers
  to the instance's own members.

The rewrite relies on the regular shape of OSQP's emitted workspace (one
top-level definition per global, initialisers made of numbers, strings and
addresses of other globals); anything else is refused loudly rather than
guessed at. OSQP's ``src/`` and headers do not depend on the problem, so one
copy serves every solver of a robot: they are copied once, flattened into
``feasctrl_osqp/``, with two small patches that make OSQP's message tables
``const`` (so the library has no writable data at all), and a
deterministic ``osqp_configure.h`` (OSQP stamps the date into its own).
"""

from __future__ import annotations

import re
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import osqp
import scipy.sparse as sp

from robot.errors import GenerationError

from .records import QpProblem
from .render import render

OSQP_DIR = "feasctrl_osqp"

# (file relative to OSQP's codegen tree, text, replacement): make the message
# tables const so that they live in .rodata. Each must match exactly once.
_PATCHES = (
    ("src/error.c", "const char *OSQP_ERROR_MESSAGE[] = {", "const char *const OSQP_ERROR_MESSAGE[] = {"),
    ("src/auxil.c", "const char *OSQP_STATUS_MESSAGE[] = {", "const char *const OSQP_STATUS_MESSAGE[] = {"),
    ("inc/public/osqp_api_constants.h", "extern const char * OSQP_STATUS_MESSAGE[];",
     "extern const char * const OSQP_STATUS_MESSAGE[];"),
    ("inc/public/osqp_api_constants.h", "extern const char * OSQP_ERROR_MESSAGE[];",
     "extern const char * const OSQP_ERROR_MESSAGE[];"),
)

_DECL = re.compile(
    r"^(?P<type>[A-Za-z_]\w*)\s+(?P<name>[A-Za-z_]\w*)\s*(?:\[(?P<dim>\d+)\])?\s*(?:=\s*\{(?P<init>.*)\})?\s*$",
    re.S,
)


@dataclass
class EmittedQp:
    header: str
    source: str
    type_name: str
    n: int
    m: int
    nnz_P: int
    nnz_A: int
    A_pattern: tuple[np.ndarray, np.ndarray]
    P_pattern: tuple[np.ndarray, np.ndarray]


def _strip_comments(text: str) -> str:
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    return re.sub(r"//[^\n]*", "", text)


def _top_level_decls(body: str) -> list[str]:
    decls, depth, start = [], 0, 0
    for i, ch in enumerate(body):
        if ch == "{":
            depth += 1
        elif ch == "}":
            depth -= 1
        elif ch == ";" and depth == 0:
            decls.append(body[start:i].strip())
            start = i + 1
    if body[start:].strip():
        raise GenerationError(f"OSQP workspace: trailing text {body[start:][:60]!r}")
    return [d for d in decls if d]


# What never changes after bind(): structs of pointers and sizes, and the
# sparsity patterns and symbolic factorisation. The digest covers these, so a
# corrupted workspace is refused before OSQP follows a wrong pointer or index.
_INVARIANT_TYPES = {"OSQPSolution", "OSQPCscMatrix", "OSQPMatrix", "OSQPVectorf", "OSQPVectori", "OSQPSolver"}
_INVARIANT_ARRAYS = re.compile(r"(csc_p|csc_i|KKT_p|KKT_i|toKKT|etree|Lnz|linsys_P|linsys_L_p|linsys_L_i)$")

# Structs that mix pointers with scalars OSQP updates as it runs (rho, residuals,
# scaling factors): their fields in declaration order, OSQP 1.x embedded mode 2
# (inc/private/types.h, qdldl_interface.h, inc/public/osqp_api_types.h). Their
# pointer fields and the sizes in _INVARIANT_FIELDS are checked against what
# bind() set; their other scalars are left alone. Fields past the initialiser are 0.
_MIXED_FIELDS = {
    "OSQPData": ("n", "m", "P", "A", "q", "l", "u"),
    "OSQPWorkspace": ("data", "linsys_solver", "rho_vec", "rho_inv_vec", "constr_type", "x", "y", "z", "xz_tilde",
                      "xtilde_view", "ztilde_view", "x_prev", "z_prev", "Ax", "Px", "Aty", "xtPx", "qtx", "SC",
                      "scaled_dual_gap", "delta_y", "Atdelta_y", "delta_x", "Pdelta_x", "Adelta_x", "D_temp",
                      "D_temp_A", "E_temp", "scaling", "scaled_prim_res", "scaled_dual_res", "rho_inv",
                      "rho_updated", "last_rel_kkt"),
    "qdldl_solver": ("type", "name", "solve", "update_settings", "warm_start", "update_matrices", "update_rho_vec",
                     "nthreads", "L", "Dinv", "P", "bp", "sol", "rho_inv_vec", "sigma", "rho_inv", "n", "m", "KKT",
                     "PtoKKT", "AtoKKT", "rhotoKKT", "D", "etree", "Lnz", "iwork", "bwork", "fwork", "adj"),
    "OSQPScaling": ("c", "D", "E", "cinv", "Dinv", "Einv"),
}
_INVARIANT_FIELDS = {"OSQPData": ("n", "m"), "qdldl_solver": ("type", "nthreads", "n", "m")}
_ZERO_POINTERS = {"qdldl_solver": ("adj",)}
# Pointers OSQP itself swaps: osqp_solve swaps work->x/x_prev and z/z_prev,
# osqp_update_data_vec swaps work->z_prev/data->l and work->delta_y/data->u. Each
# member of a group points at one of the vectors the group's members were bound to.
_SWAP_GROUPS = ((("OSQPWorkspace", "x"), ("OSQPWorkspace", "x_prev")),
                (("OSQPWorkspace", "z"), ("OSQPWorkspace", "z_prev"), ("OSQPData", "l")),
                (("OSQPWorkspace", "delta_y"), ("OSQPData", "u")))
# An address as bind() writes it: &w->x, w->x (an array), &function, (Type *)&w->x.
_ADDRESS = re.compile(r"^(\([A-Za-z_]\w*\s*\*\s*\))?\s*(&\s*)?(w->)?[A-Za-z_]\w*$")


def _split_init(init: str) -> list[str]:
    """The top-level entries of a struct initialiser."""
    out, depth, cur = [], 0, []
    for ch in init:
        if ch in "({":
            depth += 1
        elif ch in ")}":
            depth -= 1
        if ch == "," and depth == 0:
            out.append("".join(cur).strip())
            cur = []
        else:
            cur.append(ch)
    if "".join(cur).strip():
        out.append("".join(cur).strip())
    return out


def _is_address(e: str) -> bool:
    return bool(_ADDRESS.match(e)) and ("&" in e or "w->" in e)


def _mixed_struct_checks(bound: dict[str, tuple[str, list[str]]]) -> list[str]:
    """C conditions that hold while the mixed structs' pointers and sizes are as bind() set them."""
    entry: dict[tuple[str, str], tuple[str, str]] = {}
    for nm, (t, entries) in bound.items():
        fields = _MIXED_FIELDS[t]
        if len(entries) > len(fields):
            raise GenerationError(f"OSQP workspace: {t} {nm} has {len(entries)} initialisers, the layout "
                                  f"codegen/emit_osqp.py knows has {len(fields)} fields (another OSQP version?)")
        for f, e in zip(fields, entries):
            entry[(t, f)] = (nm, e)
        for f in fields[len(entries):]:
            if f not in _ZERO_POINTERS.get(t, ()):
                raise GenerationError(f"OSQP workspace: {t} {nm}: field {f} has no initialiser")
            entry[(t, f)] = (nm, "0")
    swapped = {}
    for group in _SWAP_GROUPS:
        targets = [entry[k][1] for k in group]
        for k in group:
            swapped[k] = targets
    conds = []
    for (t, f), (nm, e) in entry.items():
        if (t, f) in swapped:
            conds.append("(" + " || ".join(f"w->{nm}.{f} == {v}" for v in swapped[(t, f)]) + ")")
        elif _is_address(e) or f in _INVARIANT_FIELDS.get(t, ()) or f in _ZERO_POINTERS.get(t, ()):
            conds.append(f"w->{nm}.{f} == {e}")
    return conds


def transform_workspace(ws_c: str, type_name: str, bind_name: str) -> tuple[str, str, str, str, list[str], str]:
    """Rewrite OSQP's workspace.c into (struct members, static tables, bind body, digest body, includes,
    the digest's check of the structs OSQP partly updates).

    The one step of the generator that edits text it did not write; why it is a
    rewrite and not a template: the workspace's values (scaling, the KKT
    factorisation, its patterns) are OSQP's own set-up, which only OSQP's code
    generator serialises, so the rewrite keeps every initialiser verbatim and
    changes only where it lives. The input it accepts, after comments and
    preprocessor lines are dropped: a sequence of top-level definitions
    ``Type name[N] = {numbers};`` (an array) or ``Type name = {entries};``
    (a struct: numbers, strings, and addresses of other globals), or either
    without an initialiser. The output, per global ``name``:

    * a member ``Type name[N];`` / ``Type name;`` of the struct ``<type_name>_t``;
    * an array: a ``static const Type name_init[N]`` table and a ``memcpy`` in bind();
    * a struct: an assignment of its compound literal in bind(), each reference
      to another global ``g`` made ``w->g`` (the instance's own member);
    * in the digest, the invariant structs and patterns (``_INVARIANT_*``), and
      the pointer and size fields of the mixed structs (``_MIXED_FIELDS``).

    Refused, with a GenerationError (never guessed at): a definition of another
    shape, an array initialised with addresses, a mixed struct missing, doubled or
    with more initialisers than the fields known for OSQP 1.x. Tested on its own in
    tests/test_emit_osqp.py; pipeline-wide, the emitted solvers are byte-compared
    by the regeneration tests."""
    body = _strip_comments(ws_c)
    includes = re.findall(r'^\s*#include\s+"([^"]+)"', body, flags=re.M)
    body = re.sub(r"^\s*#.*$", "", body, flags=re.M)
    decls = []
    for d in _top_level_decls(body):
        mt = _DECL.match(d)
        if not mt:
            raise GenerationError(f"OSQP workspace: unexpected declaration {d[:80]!r}")
        decls.append(mt.groupdict())
    names = {d["name"] for d in decls}
    ident = re.compile(r"\b(" + "|".join(sorted(names, key=len, reverse=True)) + r")\b")
    members, tables, bind, digest = [], [], [], []
    mixed: dict[str, tuple[str, list[str]]] = {}
    for d in decls:
        t, nm, dim, init = d["type"], d["name"], d["dim"], d["init"]
        members.append(f"  {t} {nm}[{dim}];" if dim else f"  {t} {nm};")
        if dim and t == "OSQPInt" and _INVARIANT_ARRAYS.search(nm):
            digest.append(f"  h = digest_ints(h, w->{nm}, {dim});")
        elif (not dim and t in _INVARIANT_TYPES) or (dim and _INVARIANT_ARRAYS.search(nm)):
            digest.append(f"  h = digest_bytes(h, &w->{nm}, sizeof(w->{nm}));")
        if init is None:
            if not dim and t in _MIXED_FIELDS:
                raise GenerationError(f"OSQP workspace: {t} {nm} has no initialiser")
            continue
        init = init.strip().rstrip(",")
        if dim:
            if ident.search(init):
                raise GenerationError(f"OSQP workspace: array {nm} is initialised with addresses")
            tables.append(f"static const {t} {nm}_init[{dim}] = {{\n  {init}\n}};")
            bind.append(f"  memcpy(w->{nm}, {nm}_init, sizeof(w->{nm}));")
        else:
            init = ident.sub(lambda m_: f"w->{m_.group(1)}", init)
            bind.append(f"  w->{nm} = ({t}){{\n    {init}\n  }};")
            if t in _MIXED_FIELDS:
                mixed[nm] = (t, _split_init(init))
    found = sorted(t for t, _ in mixed.values())
    if found != sorted(_MIXED_FIELDS):
        raise GenerationError(f"OSQP workspace: expected one each of {sorted(_MIXED_FIELDS)}, found {found}")
    conds = _mixed_struct_checks(mixed)
    vec_fn = ("/* The pointers and sizes of the structs whose other fields OSQP updates as it runs. */\n"
              f"static int mixed_structs_bound(const {type_name}_t *w) {{\n"
              "  return " + " &&\n         ".join(conds) + ";\n}")
    digest.append("  h = digest_bytes(h, &(int){mixed_structs_bound(w)}, sizeof(int));")
    return "\n".join(members), "\n\n".join(tables), "\n".join(bind), "\n".join(digest), includes, vec_fn


def _parse_int_table(ws_c: str, name: str) -> np.ndarray:
    m = re.search(rf"\b{name}\[\d+\]\s*=\s*\{{(.*?)\}};", ws_c, flags=re.S)
    if not m:
        raise GenerationError(f"OSQP workspace: table {name} not found")
    return np.array([int(v) for v in m.group(1).replace("\n", " ").split(",") if v.strip()], dtype=int)


def emit_qp(problem: QpProblem, type_name: str, banner: str) -> EmittedQp:
    """Set the QP up in OSQP, generate embedded code, and rewrite it per-instance."""
    P = sp.csc_matrix(problem.P)
    A = sp.csc_matrix(problem.A)
    if np.any(P.data == 0) or np.any(A.data == 0):
        raise GenerationError(f"{problem.name}: representative values must be non-zero to keep the pattern")
    solver = osqp.OSQP()
    solver.setup(P, problem.q, A, problem.l, problem.u, verbose=False, **problem.settings)
    prefix = "ws_"
    with tempfile.TemporaryDirectory() as tmp:
        solver.codegen(tmp, parameters="matrices", prefix=prefix, extension_name=None,
                       force_rewrite=True, include_codegen_src=False)
        ws_c = (Path(tmp) / f"{prefix}workspace.c").read_text()
    # The runtime fills A's values column by column in its own fixed order:
    # check OSQP kept exactly the pattern we gave it.
    Ap = _parse_int_table(ws_c, f"{prefix}data_A_csc_p")
    Ai = _parse_int_table(ws_c, f"{prefix}data_A_csc_i")
    A.sort_indices()
    if not (np.array_equal(Ap, A.indptr) and np.array_equal(Ai, A.indices)):
        raise GenerationError(f"{problem.name}: OSQP changed the sparsity pattern of A")
    members, tables, bind, digest, includes, vec_fn = transform_workspace(ws_c, type_name, f"{type_name}_bind")
    inc = "\n".join(f'#include "{OSQP_DIR}/{Path(i).name}"' for i in includes)
    st = problem.settings
    header = render("osqp_solver.h.in", banner=banner, guard=type_name.upper() + "_H", problem=problem.name,
                    type=type_name, upper=type_name.upper(), includes=inc, members=members,
                    max_iter=st["max_iter"], scaling=st["scaling"], check_termination=st["check_termination"],
                    adaptive_rho_interval=st["adaptive_rho_interval"])
    source = render("osqp_solver.c.in", banner=banner, type=type_name, tables=tables, bind=bind, mixed=vec_fn,
                    digest=digest)
    return EmittedQp(header=header, source=source, type_name=type_name, n=A.shape[1], m=A.shape[0],
                     nnz_P=P.nnz, nnz_A=A.nnz, A_pattern=(A.indptr.copy(), A.indices.copy()),
                     P_pattern=(P.indptr.copy(), P.indices.copy()))


def copy_osqp_sources(dest: Path, banner: str) -> list[Path]:
    """Copy OSQP's embedded sources and headers, flattened and patched, into dest/feasctrl_osqp."""
    import importlib.resources

    src_root = Path(str(importlib.resources.files("osqp.codegen").joinpath("codegen_src")))
    out = dest / OSQP_DIR
    out.mkdir(parents=True, exist_ok=True)
    texts: dict[str, str] = {}
    for p in sorted(src_root.rglob("*")):
        if p.suffix in (".c", ".h") and p.name != "osqp_configure.h":
            texts[str(p.relative_to(src_root))] = p.read_text()
    for rel, old, new in _PATCHES:
        if texts.get(rel, "").count(old) != 1:
            raise GenerationError(f"OSQP {osqp.__version__}: patch target not found once in {rel}: {old!r}")
        texts[rel] = texts[rel].replace(old, new)
    names = [Path(r).name for r in texts]
    if len(set(names)) != len(names):
        raise GenerationError("OSQP sources: file names collide when flattened")
    written = []
    for rel, text in sorted(texts.items()):
        target = out / Path(rel).name
        target.write_text(f"{banner}\n/* OSQP {osqp.__version__} ({rel}), Apache-2.0. */\n{text}")
        written.append(target)
    cfg = out / "osqp_configure.h"
    cfg.write_text(render("osqp_configure.h.in", banner=banner))
    written.append(cfg)
    return written
