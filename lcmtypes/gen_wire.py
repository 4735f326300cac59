"""Generate the wire layouts of the LCM types (lcmtypes/*.lcm) for the bounds-checked
decode of every receiver, in C and Python, and the list of fuzz targets
(lcmtypes/receivers.toml).

Usage: python3 lcmtypes/gen_wire.py OUT.h OUT.py OUT.mk RECEIVERS.toml TYPE.lcm...
(any output may be "-": not written)

OUT.h   C: one `lcm_wire_type` table per type (rt_ctrl/runtime/wire/lcm_wire.h walks it) and the
        index of every field (WAM_WIRE_<TYPE>_F_<FIELD>).
OUT.py  Python: the same tables (wamlcm.wire_layout, walked by wamlcm.wire).
OUT.mk  make: FUZZ_WIRE_TYPES (every type) and FUZZ_RECV (every C receiver/type pair),
        the targets of tests/fuzz.

Every string and every variable-length array must have a cap declared as an LCM
`const` in its struct: a string `foo` needs `FOO_MAX` (characters, without the NUL), a
variable dimension `n_foo` needs `N_FOO_MAX`. Generation fails without one, so a new
message cannot come without its limits. A cap of the same name has one value in every
type (e.g. CONTROLLER_ID_MAX). Every type needs a receiver in receivers.toml, and every
receiver names a type that exists.
"""
from __future__ import annotations

import re
import sys
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

BANNER = "generated from the lcmtypes/ .lcm files by lcmtypes/gen_wire.py; DO NOT MODIFY"
SIZES = {"int8_t": 1, "byte": 1, "boolean": 1, "int16_t": 2, "int32_t": 4, "int64_t": 8,
         "float": 4, "double": 8}
KIND = {"int8_t": "I8", "byte": "U8", "boolean": "I8", "int16_t": "I16", "int32_t": "I32",
        "int64_t": "I64", "float": "F32", "double": "F64", "string": "STR"}
FIELDS_MAX = 64  # rt_ctrl/runtime/wire/lcm_wire.h LCM_WIRE_FIELDS_MAX
INT_TYPES = ("int8_t", "int16_t", "int32_t", "int64_t")
IDENT = r"[A-Za-z_][A-Za-z0-9_]*"


class GenError(SystemExit):
    pass


@dataclass
class Field:
    name: str
    type: str
    fixed: int = 1              # product of the constant dimensions
    var_dim: str | None = None  # the field that gives the variable dimension
    var_index: int = -1
    var_max: int = 0
    str_max: int = 0


@dataclass
class Struct:
    name: str
    path: str
    consts: dict[str, int] = field(default_factory=dict)
    fields: list[Field] = field(default_factory=list)


def _strip_comments(text: str) -> str:
    text = re.sub(r"/\*.*?\*/", lambda m: "\n" * m.group(0).count("\n"), text, flags=re.S)
    return re.sub(r"//[^\n]*", "", text)


def parse(path: Path) -> Struct:
    text = _strip_comments(path.read_text())
    m = re.search(rf"\bstruct\s+({IDENT})\s*\{{(.*)\}}", text, flags=re.S)
    if not m or text.count("struct ") != 1:
        raise GenError(f"{path}: expected exactly one struct")
    s = Struct(m.group(1), str(path))
    for stmt in (x.strip() for x in m.group(2).split(";")):
        if not stmt:
            continue
        c = re.fullmatch(rf"const\s+({IDENT})\s+(.*)", stmt, flags=re.S)
        if c:
            for part in c.group(2).split(","):
                kv = re.fullmatch(rf"\s*({IDENT})\s*=\s*(-?(?:0x[0-9a-fA-F]+|\d+))\s*", part)
                if not kv or c.group(1) not in INT_TYPES:
                    raise GenError(f"{path}: struct {s.name}: const '{part.strip()}': integer consts only")
                s.consts[kv.group(1)] = int(kv.group(2), 0)
            continue
        f = re.fullmatch(rf"({IDENT}(?:\.{IDENT})?)\s+({IDENT})\s*((?:\[\s*\w+\s*\]\s*)*)", stmt, flags=re.S)
        if not f:
            raise GenError(f"{path}: struct {s.name}: cannot read '{stmt}'")
        typ, name, dims = f.group(1), f.group(2), re.findall(r"\[\s*(\w+)\s*\]", f.group(3))
        if typ not in KIND:
            raise GenError(f"{path}: struct {s.name}: field {name}: type {typ} is not a primitive "
                           "(nested types are not supported by the wire check)")
        fd = Field(name, typ)
        known = {x.name: i for i, x in enumerate(s.fields)}
        for d in dims:
            if d.isdigit():
                fd.fixed *= int(d)
                continue
            if fd.var_dim is not None:
                raise GenError(f"{path}: struct {s.name}: field {name}: one variable dimension at most")
            if d not in known or s.fields[known[d]].type not in INT_TYPES or s.fields[known[d]].fixed != 1 \
                    or s.fields[known[d]].var_dim:
                raise GenError(f"{path}: struct {s.name}: field {name}: dimension {d} is not an earlier integer field")
            cap = d.upper() + "_MAX"
            if cap not in s.consts:
                raise GenError(f"{path}: struct {s.name}: variable array {name}[{d}] has no cap: "
                               f"declare `const int32_t {cap} = ...;` in the struct")
            fd.var_dim, fd.var_index, fd.var_max = d, known[d], s.consts[cap]
        if typ == "string":
            if dims:
                raise GenError(f"{path}: struct {s.name}: field {name}: arrays of strings are not supported")
            cap = name.upper() + "_MAX"
            if cap not in s.consts:
                raise GenError(f"{path}: struct {s.name}: string {name} has no cap: "
                               f"declare `const int32_t {cap} = ...;` (characters, without the NUL)")
            fd.str_max = s.consts[cap]
        if not (0 <= fd.var_max < 2**31 and 0 <= fd.str_max < 2**31 - 1):
            raise GenError(f"{path}: struct {s.name}: field {name}: a cap outside 0..2^31-2")
        s.fields.append(fd)
    if not s.fields or len(s.fields) > FIELDS_MAX:
        raise GenError(f"{path}: struct {s.name}: {len(s.fields)} fields, the wire check takes 1..{FIELDS_MAX}")
    return s


def check_caps(structs: list[Struct]) -> None:
    seen: dict[str, tuple[int, str]] = {}
    for s in structs:
        for k, v in s.consts.items():
            if not k.endswith("_MAX"):
                continue
            if k in seen and seen[k][0] != v:
                raise GenError(f"{s.path}: {k} = {v}, but {seen[k][1]} has {seen[k][0]}: one value for every type")
            seen.setdefault(k, (v, s.name))


def load_receivers(path: Path, types: set[str]) -> list[dict[str, str]]:
    with path.open("rb") as f:
        doc = tomllib.load(f)
    recv = doc.get("receiver")
    if not isinstance(recv, list) or not recv or set(doc) != {"receiver"}:
        raise GenError(f"{path}: expected [[receiver]] tables")
    out = []
    for i, r in enumerate(recv):
        if set(r) != {"name", "lang", "channel", "types"} or r["lang"] not in ("c", "python") \
                or not re.fullmatch(r"[a-z][a-z0-9_]*", str(r["name"])) or not isinstance(r["types"], list):
            raise GenError(f"{path}: receiver {i + 1}: keys name (lower_case), lang (c|python), channel, types")
        for t in r["types"]:
            if t not in types:
                raise GenError(f"{path}: receiver {r['name']}: type {t} is not in lcmtypes/")
            out.append({"name": r["name"], "lang": r["lang"], "channel": r["channel"], "type": t})
    missing = types - {r["type"] for r in out}
    if missing:
        raise GenError(f"{path}: no receiver for {', '.join(sorted(missing))}: every type is received and fuzzed")
    return out


def c_header(structs: list[Struct]) -> str:
    h = [f"/* {BANNER} */", "#ifndef WAM_WIRE_H", "#define WAM_WIRE_H", "", '#include "runtime/wire/lcm_wire.h"', ""]
    h += [f'#include "wamlcm_{s.name}.h"' for s in structs]
    for s in structs:
        up = s.name.upper()
        h += ["", f"/* {s.name} ({s.path}) */"]
        h += [f"#define WAM_WIRE_{up}_F_{f.name.upper()} {i}" for i, f in enumerate(s.fields)]
        h.append(f"static const lcm_wire_field wam_wire_{s.name}_fields[] __attribute__((unused)) = {{")
        for f in s.fields:
            h.append(f'    {{ "{f.name}", LCM_WIRE_{KIND[f.type]}, {f.fixed}, {f.var_index}, '
                     f"{f.var_max}LL, {f.str_max} }},")
        h.append("};")
        h.append(f"static const lcm_wire_type wam_wire_{s.name} __attribute__((unused)) = {{")
        h.append(f'    "{s.name}", __wamlcm_{s.name}_get_hash, {len(s.fields)}, wam_wire_{s.name}_fields')
        h.append("};")
    h += ["", "/* Every type, for tools that take a type by name. */",
          "static const lcm_wire_type *const wam_wire_types[] __attribute__((unused)) = {"]
    h += [f"    &wam_wire_{s.name}," for s in structs]
    h += ["};", f"#define WAM_WIRE_N_TYPES {len(structs)}", "", "#endif", ""]
    return "\n".join(h)


def py_module(structs: list[Struct], receivers: list[dict[str, str]]) -> str:
    p = [f'"""Wire layouts of the LCM types ({BANNER}).', "",
         "LAYOUTS[type] = tuple of (name, kind, fixed, var_index, var_max, str_max) per field,",
         'walked by wamlcm.wire; RECEIVERS: (receiver, lang, channel, type) of lcmtypes/receivers.toml."""', ""]
    p.append("LAYOUTS: dict[str, tuple[tuple[str, str, int, int, int, int], ...]] = {")
    for s in structs:
        p.append(f'    "{s.name}": (')
        for f in s.fields:
            p.append(f'        ("{f.name}", "{KIND[f.type]}", {f.fixed}, {f.var_index}, {f.var_max}, {f.str_max}),')
        p.append("    ),")
    p.append("}")
    p.append("RECEIVERS: tuple[tuple[str, str, str, str], ...] = (")
    p += [f'    ("{r["name"]}", "{r["lang"]}", "{r["channel"]}", "{r["type"]}"),' for r in receivers]
    p += [")", ""]
    return "\n".join(p)


def make_fragment(structs: list[Struct], receivers: list[dict[str, str]]) -> str:
    c_recv = [f"{r['name']}__{r['type']}" for r in receivers if r["lang"] == "c"]
    return "\n".join([f"# {BANNER}", "FUZZ_WIRE_TYPES := " + " ".join(s.name for s in structs),
                      "FUZZ_RECV := " + " ".join(c_recv), ""])


def main(argv: list[str]) -> int:
    if len(argv) < 6:
        print(__doc__, file=sys.stderr)
        return 2
    structs = [parse(Path(a)) for a in argv[5:]]
    names = [s.name for s in structs]
    if len(set(names)) != len(names):
        raise GenError("two .lcm files define the same struct")
    check_caps(structs)
    receivers = load_receivers(Path(argv[4]), set(names))
    for out, text in ((argv[1], c_header(structs)), (argv[2], py_module(structs, receivers)),
                      (argv[3], make_fragment(structs, receivers))):
        if out == "-":
            continue
        p = Path(out)
        p.parent.mkdir(parents=True, exist_ok=True)
        if not p.exists() or p.read_text() != text:
            p.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
