#!/usr/bin/env python3
"""No import cycle between the files of src/.

Reads every path a file names through `crate::` or `super::` (in `use` lines, grouped imports
and inline paths alike), resolves it to the file that defines it, and fails on a cycle in the
graph of files. A path to a folder's `mod.rs` that the folder only re-exports (`pub use x::Item`
or `pub use x::*`) is followed to the child file that defines the item, so that a re-export is
not counted as an import of the folder. `mod x;` declarations are not imports, but a `use x::Item`
of a declared child (a re-export, say) is. Test modules
inside a file are read with it: a cycle through a test is still a cycle.

Exit status 1 prints each cycle as the chain of files.
"""
import re
import sys
from pathlib import Path

SRC = Path(__file__).resolve().parent.parent / "src"
RAW = re.compile(r"b?r(#*)\"")
CHAR = re.compile(r"'(?:\\[^']{1,10}|[^'\\])'")
IDENT = re.compile(r"\w")
ITEM = re.compile(r"\bpub(?:\([^)]*\))?\s+(?:struct|enum|fn|trait|type|const|static|mod|use)\s+(\w+)")


def strip(text: str) -> str:
    """The code without comments, string literals or char literals, read left to right as the
    compiler does (a quote inside a comment, or `r"` at the end of a string, starts nothing)."""
    out, i, n = [], 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("//", i):
            while i < n and text[i] != "\n":
                i += 1
        elif text.startswith("/*", i):
            depth, i = 1, i + 2
            while i < n and depth:
                if text.startswith("/*", i):
                    depth, i = depth + 1, i + 2
                elif text.startswith("*/", i):
                    depth, i = depth - 1, i + 2
                else:
                    i += 1
        elif (m := RAW.match(text, i)) and (i == 0 or not IDENT.match(text[i - 1])):
            end = text.find('"' + m.group(1), m.end())
            out.append('""')
            i = n if end < 0 else end + 1 + len(m.group(1))
        elif c == '"':
            i += 1
            while i < n and text[i] != '"':
                i += 2 if text[i] == "\\" else 1
            out.append('""')
            i += 1
        elif c == "'" and (m := CHAR.match(text, i)):
            out.append("' '")
            i = m.end()
        else:
            out.append(c)
            i += 1
    return "".join(out)


def module_of(path: Path) -> list:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] in ("mod", "lib", "main"):
        parts = parts[:-1]
    return parts


def file_of(parts: list):
    """The file of module `parts`, or None."""
    base = SRC.joinpath(*parts) if parts else SRC / "lib.rs"
    for candidate in (base.with_suffix(".rs"), base / "mod.rs"):
        if parts and candidate.is_file():
            return candidate
    return SRC / "lib.rs" if not parts else None


def expand(tree: str) -> list:
    """`a::{b, c::{d, e}}` as ['a::b', 'a::c::d', 'a::c::e']."""
    tree = tree.strip()
    depth, start = 0, None
    for i, ch in enumerate(tree):
        if ch == "{":
            if depth == 0:
                start = i
            depth += 1
        elif ch == "}":
            depth -= 1
            if depth == 0:
                prefix, inner = tree[:start], tree[start + 1 : i]
                items, level, last = [], 0, 0
                for j, c in enumerate(inner + ","):
                    if c == "{":
                        level += 1
                    elif c == "}":
                        level -= 1
                    elif c == "," and level == 0:
                        if inner[last:j].strip():
                            items.append(inner[last:j])
                        last = j + 1
                return [p for item in items for p in expand(prefix + item.strip())]
    return [tree]


def paths_in(code: str, module: list):
    """Every absolute module path (as a list of names) that `code`, the code of `module`, names."""
    found = []
    # Inline modules (`mod tests { ... }`) shift what `super` means inside them.
    inline = []
    for match in re.finditer(r"\bmod\s+(\w+)\s*\{", code):
        depth, i = 1, match.end()
        while depth and i < len(code):
            depth += {"{": 1, "}": -1}.get(code[i], 0)
            i += 1
        inline.append((match.start(), i, match.group(1)))

    def base_at(offset: int) -> list:
        nested = [name for start, end, name in inline if start < offset < end]
        return module + nested

    uses = []
    for match in re.finditer(r"\buse\s+((?:crate|super|self)\b[^;]*);", code):
        uses.append((match.start(), match.end()))
        for path in expand(match.group(1)):
            found.append((match.start(), path))
    # Uniform paths: `use child::Item` names a module this one declares (`mod child;`).
    children = set(re.findall(r"\bmod\s+(\w+)\s*;", code))
    for match in re.finditer(r"\buse\s+(\w+)(::[^;]*);", code):
        if match.group(1) in children:
            for path in expand(match.group(1) + match.group(2)):
                found.append((match.start(), "self::" + path))
    for match in re.finditer(r"(?<![\w:])((?:crate|super)(?:::\w+)+)", code):
        # `use` lines are read whole above; `pub(in crate::x)` is a visibility, not an import.
        if any(start <= match.start() < end for start, end in uses):
            continue
        if not re.search(r"\(\s*in\s+$", code[max(0, match.start() - 8) : match.start()]):
            found.append((match.start(), match.group(1)))
    for offset, path in found:
        path = re.sub(r"\s+as\s+\w+$", "", path.strip())
        names = [n for n in path.split("::") if n]
        base = base_at(offset)
        if names[0] == "crate":
            names = names[1:]
        else:
            while names and names[0] in ("super", "self"):
                if names.pop(0) == "super":
                    base = base[:-1]
            names = base + names
        yield [n for n in names if n != "*"]


def reexports(mod_file: Path) -> dict:
    """What a folder's `mod.rs` re-exports: item name to the child module that defines it, and
    '*' to the children it re-exports whole."""
    code = strip(mod_file.read_text(encoding="utf-8"))
    table = {"*": []}
    for match in re.finditer(r"\bpub\s+use\s+(?:self::)?([^;]*);", code):
        for path in expand(match.group(1)):
            names = path.split("::")
            if names[0] in ("crate", "super"):
                continue
            if names[-1] == "*":
                table["*"].append(names[0])
            else:
                table[names[-1]] = names[0]
    return table


def resolve(names: list):
    """The file that defines the item at `names`."""
    for cut in range(len(names), -1, -1):
        target = file_of(names[:cut])
        if target is None:
            continue
        item = names[cut] if cut < len(names) else None
        if target.name == "mod.rs" and item is not None:
            table = reexports(target)
            child = table.get(item)
            if child is None:
                for glob in table["*"]:
                    child_file = file_of(names[:cut] + [glob])
                    if child_file and item in ITEM.findall(strip(child_file.read_text(encoding="utf-8"))):
                        child = glob
                        break
            if child is not None:
                return resolve(names[:cut] + [child] + names[cut + 1 :])
        return target
    return None


def main() -> int:
    files = sorted(SRC.rglob("*.rs"))
    graph = {f: set() for f in files}
    for f in files:
        code = strip(f.read_text(encoding="utf-8"))
        for names in paths_in(code, module_of(f)):
            target = resolve(names)
            if target is not None and target != f:
                graph[f].add(target)
    # Tarjan's strongly connected components; a component of two or more files is a cycle.
    index, low, stack, on_stack, cycles, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                cycles.append(component)

    sys.setrecursionlimit(10000)
    for v in files:
        if v not in index:
            visit(v)
    edges = sum(len(targets) for targets in graph.values())
    for component in cycles:
        members = set(component)
        # One chain through the component, from its first file back to it.
        start = min(component)
        chain, seen = [start], {start}
        while True:
            nxt = sorted(w for w in graph[chain[-1]] if w in members)
            back = [w for w in nxt if w == start]
            if back and len(chain) > 1:
                break
            fresh = [w for w in nxt if w not in seen]
            if not fresh:
                break
            chain.append(fresh[0])
            seen.add(fresh[0])
        print("import cycle: " + " -> ".join(str(p.relative_to(SRC.parent)) for p in chain + [start]))
        print(f"  ({len(component)} files in the cycle: "
              + ", ".join(sorted(str(p.relative_to(SRC.parent)) for p in component)) + ")")
    print(f"{len(files)} files, {edges} imports between them, {len(cycles)} cycles")
    return 1 if cycles else 0


if __name__ == "__main__":
    sys.exit(main())
