#!/usr/bin/env python3
"""Fails, naming each one, when a public declaration in include/conesight has no /// comment.

The project's rule (docs/conventions.md, "Code"): every public declaration carries a `///`
comment that gives its units, frames, preconditions and what failure means. A declaration
counts as documented when a `///` line stands right above it (no blank line between; a
`template <...>` line may come between) or when it ends in a trailing `///<` comment.

Not checked, because they are not declarations a user reads: inline function bodies,
enumerators (the enum's comment covers them), `private:` and `protected:` sections and
whatever is nested in them, `friend` and `static_assert` lines, and the continuation lines of
a declaration that spans several lines.

Usage: scripts/check_doc_comments.py [HEADER...]   (default: every header under include/)
"""
import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent


def code_part(line):
    """The line without its comment (string literals with // are not expected in headers)."""
    at = line.find("//")
    return line if at < 0 else line[:at]


def shown(path):
    """The path relative to the repository when it lies in it."""
    try:
        return path.relative_to(ROOT)
    except ValueError:
        return path


def check(path):
    missing = []
    # Each scope: (kind, access); kind is "ns", "class", "enum" or "body".
    scopes = [("ns", "public")]
    doc_above = False
    continuing = False  # the previous code line did not end its statement
    for number, raw in enumerate(path.read_text().splitlines(), start=1):
        stripped = raw.strip()
        if not stripped:
            doc_above = False
            continue
        if stripped.startswith("///"):
            doc_above = True
            continue
        code = code_part(raw).strip()
        if not code:  # a plain // comment or a NOLINT line
            continue
        if code.startswith("#"):
            doc_above = False
            continuing = code.endswith("\\")
            continue
        kind, access = scopes[-1]
        if kind == "class" and re.fullmatch(r"(public|protected|private)\s*:", code):
            scopes[-1] = (kind, code.rstrip(":").strip())
            doc_above = False
            continue
        hidden = any(k in ("body", "enum") for k, _ in scopes) or any(
            a != "public" for _, a in scopes)
        is_template_line = bool(re.fullmatch(r"template\s*<.*>", code))
        starts_declaration = not continuing and not hidden and not code.startswith("}")
        skipped = re.match(r"(namespace\b|using namespace\b|friend\b|static_assert\b|extern\b)",
                           code)
        if starts_declaration and not skipped and not is_template_line:
            if not doc_above and "///<" not in raw:
                missing.append(f"{shown(path)}:{number}: {code[:90]}")
        if not is_template_line:
            doc_above = False
        continuing = not (code.endswith((";", "{", "}", ":")) or is_template_line)
        # Scopes opened and closed on this line, in order.
        head = code
        for char in code:
            if char == "{":
                if re.match(r"(template\s*<.*>\s*)?(class|struct|union)\b", head) and \
                        not re.search(r"\)\s*(const\s*)?(noexcept\s*)?\{", head):
                    nested_class = re.match(r"(template\s*<.*>\s*)?class\b", head)
                    scopes.append(("class", "private" if nested_class else "public"))
                elif re.match(r"enum\b", head):
                    scopes.append(("enum", "public"))
                elif re.match(r"namespace\b|extern\b", head):
                    scopes.append(("ns", "public"))
                else:
                    scopes.append(("body", "public"))
                head = ""
            elif char == "}":
                if len(scopes) > 1:
                    scopes.pop()
                head = ""
    return missing


def main(argv):
    headers = [pathlib.Path(a).resolve() for a in argv[1:]] or sorted(
        (ROOT / "include").rglob("*.h"))
    missing = []
    for header in headers:
        missing += check(header)
    if missing:
        print(f"check_doc_comments: {len(missing)} public declarations without a /// comment "
              "(units, frames, preconditions, what failure means):", file=sys.stderr)
        for m in missing:
            print(f"  {m}", file=sys.stderr)
        return 1
    print(f"check_doc_comments: every public declaration of {len(headers)} headers has a ///"
          " comment")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
